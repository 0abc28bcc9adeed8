use super::*;
use crate::net::{Architecture, engine};
use rand::{Rng, SeedableRng};

fn states(n: usize, seed: u64) -> Vec<[f64; 4]> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| std::array::from_fn(|_| rng.gen_range(-4.0..4.0)))
        .collect()
}

/// Both builds against the f64 engine's input gradient (an independent layout: points in
/// rows), on the default network, a narrow one whose width leaves partial tiles, and the
/// time-to-go output; batch sizes below, at and across block boundaries.
#[test]
fn velocity_gradients_match_the_f64_engine() {
    for (a, arch) in crate::net::test_architectures(10.0).into_iter().enumerate() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(a as u64);
        let mut net = DgmNet::<f32>::glorot(arch, &mut rng);
        for p in &mut net.params {
            *p *= 1.3;
        }
        let net64: DgmNet<f64> = net.cast();
        let lanes = LaneNet::new(&net);
        for n in [1, 63, 64, 65, 300] {
            let st = states(n, 7 + n as u64);
            let time = 2.5;
            let x: Vec<f64> = st
                .iter()
                .flat_map(|s| std::iter::once(time).chain(s.iter().copied()))
                .collect();
            let (_, g) = engine::values_and_gradients(&net64, &x, 16);
            let mut builds = vec![("portable", false)];
            if simd_build() {
                builds.push(("avx512", true));
            }
            let scale = g
                .chunks(INPUTS)
                .flat_map(|g| [g[3].abs(), g[4].abs()])
                .fold(0.0f64, f64::max);
            for (name, simd) in builds {
                let got = lanes.velocity_gradients_with(&st, time, simd);
                assert_eq!(got.len(), n);
                for (i, (got, want)) in got.iter().zip(g.chunks(INPUTS)).enumerate() {
                    for v in 0..2 {
                        let err = (got[v] - want[3 + v]).abs();
                        assert!(
                            err <= 2e-5 * scale.max(1e-3) + 1e-5 * want[3 + v].abs(),
                            "{name} arch {a} n {n} state {i} v {v}: {} vs {}",
                            got[v],
                            want[3 + v]
                        );
                    }
                }
            }
        }
    }
}

/// The two builds agree closely with each other (same f32 operations, different order).
#[test]
fn builds_agree() {
    if !simd_build() {
        return;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let net = DgmNet::<f32>::glorot(Architecture::default(), &mut rng);
    let lanes = LaneNet::new(&net);
    let st = states(200, 1);
    let a = lanes.velocity_gradients_with(&st, 1.0, false);
    let b = lanes.velocity_gradients_with(&st, 1.0, true);
    for (a, b) in a.iter().zip(&b) {
        for v in 0..2 {
            assert!(
                (a[v] - b[v]).abs() <= 1e-5 * (1.0 + a[v].abs()),
                "{a:?} vs {b:?}"
            );
        }
    }
}
