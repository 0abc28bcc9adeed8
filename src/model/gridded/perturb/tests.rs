use super::*;
use crate::model::gridded::{ReadOptions, read};

/// An `n x n` grid of spacing `h` (m) at the given times, `u = t / 3600`, `v = 0.1`, land in
/// the square of the first `land` nodes of both axes.
fn grid(n: usize, h: f64, times: &[f64], land: usize, projection: Projection) -> GriddedCurrent {
    let nt = times.len();
    let mut u = Vec::new();
    for &t in times {
        u.extend(std::iter::repeat_n((t / 3600.0) as f32, n * n));
    }
    let is_land: Vec<bool> = (0..n * n).map(|c| c / n < land && c % n < land).collect();
    for k in 0..nt {
        for c in 0..n * n {
            if is_land[c] {
                u[k * n * n + c] = 0.0;
            }
        }
    }
    let v = (0..nt * n * n)
        .map(|q| if is_land[q % (n * n)] { 0.0 } else { 0.1 })
        .collect();
    GriddedCurrent {
        x: (0..n).map(|i| i as f64 * h).collect(),
        y: (0..n).map(|j| j as f64 * h - 1000.0).collect(),
        times: times.to_vec(),
        u,
        v,
        land: is_land,
        projection,
        mapping: Err("a test grid".into()),
        variables: ["u".into(), "v".into()],
        depth_index: None,
        checksum: "c".into(),
    }
}

fn settings(rms: f64, length: f64, seed: u64) -> Perturbation {
    Perturbation {
        time_shift: 0.0,
        rms,
        length,
        period: 21_600.0,
        seed,
    }
}

/// The added error's RMS over the water is the one asked for; land stays land and 0.
#[test]
fn the_error_has_the_rms_asked_for_and_spares_the_land() {
    let g = grid(
        60,
        500.0,
        &[0.0, 3600.0, 7200.0],
        10,
        Projection::Projected { unit: 1.0 },
    );
    let p = perturb(&g, &settings(0.2, 4000.0, 3)).unwrap();
    assert_eq!(p.land, g.land);
    let (mut s, mut c) = (0.0, 0);
    for q in 0..g.u.len() {
        let (du, dv) = ((p.u[q] - g.u[q]) as f64, (p.v[q] - g.v[q]) as f64);
        if g.land[q % 3600] {
            assert_eq!((p.u[q], p.v[q]), (0.0, 0.0));
        } else {
            s += du * du + dv * dv;
            c += 1;
        }
    }
    assert!(
        ((s / c as f64).sqrt() - 0.2).abs() < 1e-5,
        "{}",
        (s / c as f64).sqrt()
    );
    // Reproducible from the seed, another seed another error.
    assert_eq!(perturb(&g, &settings(0.2, 4000.0, 3)).unwrap(), p);
    assert_ne!(perturb(&g, &settings(0.2, 4000.0, 4)).unwrap().u, p.u);
    // RMS 0 and no shift: the forecast itself.
    assert_eq!(perturb(&g, &settings(0.0, 4000.0, 3)).unwrap().u, g.u);
}

/// The spatial correlation of the error follows `exp(-r^2 / (2 L^2))`: about 0.61 at lag
/// `L`, about 0.14 at `2 L`, near 0 at `4 L` (averaged over seeds, 64 modes each).
#[test]
fn the_error_is_correlated_over_the_length_asked_for() {
    let (n, h, l) = (120, 250.0, 2000.0);
    let g = grid(n, h, &[0.0], 0, Projection::Projected { unit: 1.0 });
    let lags = [8usize, 16, 32]; // L, 2L, 4L
    let mut corr = [0.0; 3];
    let seeds = 8;
    for seed in 0..seeds {
        let p = perturb(&g, &settings(0.1, l, seed)).unwrap();
        let d: Vec<f64> = (0..n * n).map(|q| (p.u[q] - g.u[q]) as f64).collect();
        let var = d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64;
        for (c, &lag) in corr.iter_mut().zip(&lags) {
            let (mut s, mut m) = (0.0, 0);
            for j in 0..n {
                for i in 0..n - lag {
                    s += d[j * n + i] * d[j * n + i + lag];
                    m += 1;
                }
            }
            *c += s / m as f64 / var / seeds as f64;
        }
    }
    let want = [(-0.5f64).exp(), (-2.0f64).exp(), (-8.0f64).exp()];
    for k in 0..3 {
        assert!(
            (corr[k] - want[k]).abs() < 0.12,
            "lag {}: {corr:?} vs {want:?}",
            lags[k]
        );
    }
}

/// A shift of one hour: the new field at `t` is the forecast's at `t - 1 h` (here `u = t / 1 h`,
/// so `u - 1`), held at the first time before the range.
#[test]
fn a_time_shift_delays_the_field() {
    let g = grid(
        8,
        500.0,
        &[0.0, 3600.0, 7200.0, 10800.0],
        2,
        Projection::Projected { unit: 1.0 },
    );
    let p = perturb(
        &g,
        &Perturbation {
            time_shift: 3600.0,
            ..settings(0.0, 1000.0, 0)
        },
    )
    .unwrap();
    let at = |f: &[f32], k: usize| f[k * 64 + 63];
    assert_eq!(at(&p.u, 0), 0.0);
    for k in 1..4 {
        assert!((at(&p.u, k) - (k as f32 - 1.0)).abs() < 1e-6);
    }
    assert_eq!(p.v, g.v);
}

/// What `write_cf` writes reads back as the same grid, times, velocities and land, in metres
/// and on a longitude/latitude grid (through the inverse projection, about the same origin).
#[test]
fn the_written_field_reads_back_as_it_was() {
    let dir = std::env::temp_dir().join(format!("auv_perturb_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (name, projection) in [
        ("m.nc", Projection::Projected { unit: 1.0 }),
        (
            "deg.nc",
            Projection::Equirectangular {
                lon0: 5.0,
                lat0: 60.0,
            },
        ),
    ] {
        let g = grid(12, 400.0, &[3600.0, 7200.0], 3, projection);
        let p = perturb(&g, &settings(0.1, 2000.0, 1)).unwrap();
        let path = dir.join(name);
        write_cf(&p, "2020-01-01T00:00:00Z", "test", &path).unwrap();
        let origin = match projection {
            Projection::Equirectangular { lon0, lat0 } => Some([lon0, lat0]),
            _ => None,
        };
        let back = read(
            &path,
            &ReadOptions {
                start_time: "2020-01-01T00:00:00Z".into(),
                origin,
                ..ReadOptions::default()
            },
        )
        .unwrap();
        assert_eq!(back.land, p.land, "{name}");
        assert_eq!(back.times, p.times, "{name}");
        assert_eq!(
            (back.u.clone(), back.v.clone()),
            (p.u.clone(), p.v.clone()),
            "{name}"
        );
        for (a, b) in back.x.iter().zip(&p.x).chain(back.y.iter().zip(&p.y)) {
            assert!((a - b).abs() < 1e-6, "{name}: {a} vs {b}");
        }
        assert_eq!(back.variables, ["u".to_string(), "v".to_string()]);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_settings_are_refused_by_flag() {
    for (p, flag) in [
        (settings(-0.1, 1000.0, 0), "--rms"),
        (settings(0.1, 0.0, 0), "--length"),
        (
            Perturbation {
                period: f64::NAN,
                ..settings(0.1, 1000.0, 0)
            },
            "--period",
        ),
        (
            Perturbation {
                time_shift: f64::INFINITY,
                ..settings(0.1, 1000.0, 0)
            },
            "--time-shift",
        ),
    ] {
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains(flag), "{e}");
    }
}
