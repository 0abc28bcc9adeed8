use crate::config::target_region::conditioned_fixture;
use crate::net::Normalisation;
use crate::train::sampling::Sampler;

/// Every point of a batch carries its own target, drawn over the box off the circle and at
/// least 0.5 m from it, spread over the box; a tenth of the points lie within the
/// near-target radius of their own target; the inputs and the running cost are those of that
/// target (worked out here from the point).
#[test]
fn each_training_point_has_its_own_target() {
    let mut c = conditioned_fixture();
    c.sampling.near_target_fraction = 0.1;
    c.sampling.near_target_radius = 0.3;
    let s = Sampler::of(&c);
    let region = c.problem.target_region.unwrap();
    let obstacles = c.obstacles();
    let (ip, tp) = s.points(3, None);
    let targets: Vec<[f64; 2]> = ip.iter().chain(&tp).map(|p| [p[3], p[4]]).collect();
    assert!(targets.iter().all(|t| region.serves(*t, &obstacles)));
    assert!(
        targets
            .iter()
            .all(|t| (t[0] - 3.0).hypot(t[1] - 1.5) >= 1.5)
    );
    // Spread: targets in each half of the box, and many distinct.
    assert!(targets.iter().any(|t| t[0] < 0.0) && targets.iter().any(|t| t[0] > 2.0));
    let mut xs: Vec<f64> = targets.iter().map(|t| t[0]).collect();
    xs.dedup();
    assert!(xs.len() > targets.len() / 2);
    let near = (0.1 * ip.len() as f64).round() as usize;
    assert!(
        ip[..near]
            .iter()
            .all(|p| (p[1] - p[3]).hypot(p[2] - p[4]) <= 0.3)
    );
    let (ib, tb) = s.batch::<f64>(3, None);
    assert_eq!(tb.x.len(), 5 * tp.len());
    let problem = c.surrogate();
    for (k, p) in ip.iter().enumerate() {
        let n = Normalisation::conditioned(&c.scales(), &region, [p[3], p[4]]);
        let z = n.input(&[p[1], p[2], 0.0, 0.0], p[0]);
        assert_eq!(&ib.x[5 * k..5 * k + 5], &z);
        // L(d) + penalty, d measured to the point's own target.
        let d = (p[1] - p[3]).hypot(p[2] - p[4]);
        let penalty = problem.avoidance.penalty(&obstacles, [p[1], p[2]]);
        assert!((ib.c[k] - (problem.cost.of_distance(d) + penalty)).abs() < 1e-12);
        assert_eq!(ib.d[5 * k + 3..5 * k + 5], [0.0, 0.0]);
    }
    // The same batch again, another batch different.
    assert_eq!(s.points(3, None), (ip.clone(), tp));
    assert_ne!(s.points(4, None).0, ip);
}
