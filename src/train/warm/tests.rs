use super::*;
use crate::config::VehicleModel;
use crate::config::target_region::conditioned_fixture;
use crate::model::vehicle::State;
use crate::net::DgmNet;
use rand::{Rng, SeedableRng};

/// A water target of the fixture's box, 3.7 m from its circle.
const TARGET: [f64; 2] = [-1.0, -1.0];

/// The fixture's conditioned network (Glorot, seed 5) saved with its configuration in a file
/// of its own.
fn conditioned_model(name: &str) -> (Config, std::path::PathBuf) {
    let mut config = conditioned_fixture();
    config.seed = 5;
    let trainer = Trainer::<f64>::new(config.validated().unwrap());
    let dir = std::env::temp_dir().join(format!("auv_dgm_warm_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("model.safetensors");
    crate::checkpoint::save(&path, &trainer.net, &config, 0, 0.0, None).unwrap();
    (config, path)
}

/// The fixture's problem with the one target `target`.
fn single_target(config: &Config, target: [f64; 2]) -> Config {
    let mut c = config.clone();
    c.problem.target_region = None;
    c.problem.target = target;
    c
}

/// `V(t, s)` of `net` in the units `n`.
fn value(net: &DgmNet<f64>, n: &Normalisation, s: &State, t: f64) -> f64 {
    let z = n.input(s, t);
    n.value * net.value(&[z[1], z[2], z[3], z[4]], z[0])
}

#[test]
fn a_conditioned_model_starts_a_run_of_one_target_from_its_value_for_that_target() {
    let (conditioned, path) = conditioned_model("value");
    let single = single_target(&conditioned, TARGET);
    let warm = Trainer::<f64>::warm(single.validated().unwrap(), &path).unwrap();
    let source = crate::checkpoint::load(&path).unwrap().net;
    let at = conditioned
        .with_target(Some(crate::model::gridded::Position::Plane(TARGET)))
        .unwrap()
        .normalisation();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    for _ in 0..30 {
        let s = [rng.gen_range(-6.0..8.0), rng.gen_range(-3.0..3.0), 0.0, 0.0];
        let t = rng.gen_range(0.0..conditioned.problem.horizon);
        let (a, b) = (
            value(&source, &at, &s, t),
            value(&warm.net, &single.normalisation(), &s, t),
        );
        assert!(
            (a - b).abs() <= 1e-11 * (1.0 + a.abs()),
            "{s:?} {t}: {a} vs {b}"
        );
    }
    // The same weights taken as they are would be another function of the state.
    let s = [4.0, -1.5, 0.0, 0.0];
    let plain = value(&source, &single.normalisation(), &s, 1.0);
    assert!((plain - value(&source, &at, &s, 1.0)).abs() > 1e-6);
}

#[test]
fn a_conditioned_model_refuses_a_target_it_does_not_serve_and_a_dynamic_vehicle() {
    let (conditioned, path) = conditioned_model("refusals");
    // Outside the box (the clearance's own test is the region's: `TargetRegion::serves`; a
    // target this near the circle is refused by the problem's own checks).
    let single = single_target(&conditioned, [7.0, 0.0]);
    let e = Trainer::<f64>::warm(single.validated().unwrap(), &path).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("--init") && text.contains("is not one of them"),
        "{text}"
    );
    let mut dynamic = single_target(&conditioned, TARGET);
    dynamic.vehicle.kind = VehicleModel::Dynamic;
    dynamic.vehicle.speed = None;
    let e = Trainer::<f64>::warm(dynamic.validated().unwrap(), &path).unwrap_err();
    assert!(e.to_string().contains("kinematic vehicle"), "{e}");
}

#[test]
fn a_model_of_one_target_is_carried_over_as_it_is() {
    let (conditioned, _) = conditioned_model("plain");
    let single = single_target(&conditioned, TARGET);
    let trainer = Trainer::<f64>::new(single.validated().unwrap());
    let dir = std::env::temp_dir().join(format!("auv_dgm_warm_{}_one", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("model.safetensors");
    crate::checkpoint::save(&path, &trainer.net, &single, 0, 0.0, None).unwrap();
    let other = single_target(&conditioned, [0.0, 1.0]);
    let warm = Trainer::<f64>::warm(other.validated().unwrap(), &path).unwrap();
    assert_eq!(warm.net.params, trainer.net.params);
}
