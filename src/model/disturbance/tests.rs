use super::*;

#[test]
fn constant_field_by_hand() {
    let d = Disturbance::preset(DisturbanceName::Constant);
    let p = d.at(3.0, -7.0, 0.0);
    // 0.5 cos(pi/4) = 0.5 * 0.70710678118654752 = 0.35355339059327376
    assert!((p[0] - 0.353_553_390_593_273_8).abs() < 1e-15);
    assert!((p[1] - 0.353_553_390_593_273_8).abs() < 1e-15);
}

#[test]
fn swirl_by_hand() {
    let d = Disturbance::preset(DisturbanceName::Swirl);
    // At (8, 5): dx = 3, dy = 4, r = 5: p = (0.5*4/5, -0.5*3/5) = (0.4, -0.3).
    let p = d.at(8.0, 5.0, 0.0);
    assert!((p[0] - 0.4).abs() < 1e-14, "{p:?}");
    assert!((p[1] + 0.3).abs() < 1e-14, "{p:?}");
    // At the centre the authors' eps keeps it finite: (eps/sqrt(eps), -eps/sqrt(eps)) = (sqrt eps, -sqrt eps).
    let c = d.at(5.0, 1.0, 0.0);
    assert!((c[0] - f64::EPSILON.sqrt()).abs() < 1e-20);
    assert!((c[1] + f64::EPSILON.sqrt()).abs() < 1e-20);
    // Magnitude is |b| away from the centre (clockwise for b > 0: at (5, 2) it points to +x).
    let q = d.at(5.0, 2.0, 0.0);
    assert!((q[0] - 0.5).abs() < 1e-12 && q[1].abs() < 1e-12);
}

#[test]
fn current_by_hand() {
    let d = Disturbance::preset(DisturbanceName::Current);
    assert!((d.at(-3.0, 5.0, 0.0)[0] - 0.5).abs() < 1e-15);
    // y = 6: 0.5 * exp(-1) = 0.18393972058572117
    let p = d.at(100.0, 6.0, 0.0);
    assert!((p[0] - 0.183_939_720_585_721_17).abs() < 1e-15);
    assert_eq!(p[1], 0.0);
}

#[test]
fn sum_adds_and_none_is_zero() {
    let s = Disturbance::Sum {
        terms: vec![
            Disturbance::preset(DisturbanceName::Constant),
            Disturbance::preset(DisturbanceName::Current),
            Disturbance::None,
        ],
    };
    let p = s.at(1.0, 6.0, 0.0);
    assert!((p[0] - (0.353_553_390_593_273_8 + 0.183_939_720_585_721_17)).abs() < 1e-14);
    assert_eq!(Disturbance::None.at(1.0, 2.0, 0.0), [0.0, 0.0]);
}

#[test]
fn jacobians_match_finite_differences() {
    let fields = [
        Disturbance::preset(DisturbanceName::Swirl),
        Disturbance::preset(DisturbanceName::Current),
        Disturbance::preset(DisturbanceName::Constant),
    ];
    for d in &fields {
        for &(x, y) in &[(1.0, 2.0), (-3.0, 5.5), (7.0, -1.0)] {
            let j = d.jacobian(x, y, 0.0);
            let h = 1e-6;
            for c in 0..2 {
                let (xp, yp, xm, ym) = if c == 0 {
                    (x + h, y, x - h, y)
                } else {
                    (x, y + h, x, y - h)
                };
                let (pp, pm) = (d.at(xp, yp, 0.0), d.at(xm, ym, 0.0));
                for r in 0..2 {
                    let fd = (pp[r] - pm[r]) / (2.0 * h);
                    assert!(
                        (fd - j[r][c]).abs() < 1e-8,
                        "{d:?} ({x},{y}) J[{r}][{c}] {fd} vs {}",
                        j[r][c]
                    );
                }
            }
        }
    }
}

#[test]
fn toml_round_trip_and_unknown_field() {
    let d = Disturbance::Sum {
        terms: vec![
            Disturbance::preset(DisturbanceName::Swirl),
            Disturbance::None,
        ],
    };
    #[derive(Serialize, Deserialize)]
    struct W {
        disturbance: Disturbance,
    }
    let text = toml::to_string(&W {
        disturbance: d.clone(),
    })
    .unwrap();
    let back: W = toml::from_str(&text).unwrap();
    assert_eq!(back.disturbance, d);
    let bad = "[disturbance]\nkind = \"swirl\"\nstrength = 0.5\ncenter = [1.0, 2.0]\n";
    let err = toml::from_str::<W>(bad)
        .err()
        .expect("unknown field must fail")
        .to_string();
    assert!(err.contains("center"), "{err}");
}

#[test]
fn validate_rejects_zero_width() {
    let d = Disturbance::Current {
        strength: 1.0,
        centre_y: 0.0,
        width: 0.0,
    };
    assert!(d.validate().unwrap_err().to_string().contains("width"));
}
