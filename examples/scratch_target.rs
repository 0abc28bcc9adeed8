use auv_dgm::config::{Config, Overrides, Preset};
use auv_dgm::control::evaluate::Protocol;
use auv_dgm::model::disturbance::DisturbanceName;
fn main() {
    let base = Config::assemble(
        &Config::preset(Preset::Quick, DisturbanceName::None),
        Some(std::path::Path::new("missions/norkyst_kinematic.toml")),
        Overrides::default(),
    )
    .unwrap();
    let land0 = Protocol::of(&base).land().unwrap().clone();
    let mut out = vec![];
    for dy in (-30..=30).step_by(3) {
        for dx in (-30..=30).step_by(3) {
            let t = [
                -2824000.0 + dx as f64 * 1000.0,
                -1298000.0 + dy as f64 * 1000.0,
            ];
            let sd = land0.signed_distance_and_gradient(t).0;
            if !(1500.0..2500.0).contains(&sd) {
                continue;
            }
            let mut cfg = base.clone().into_inner();
            cfg.problem.target = t;
            let Ok(cfg) = cfg.validated() else { continue };
            let p = Protocol::of(&cfg);
            let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(99);
            let Ok(st) =
                auv_dgm::train::sampling::ring_states(&cfg, 100, [15000.0, 35000.0], &mut rng)
            else {
                continue;
            };
            let b = p.rollout(&st, &p.baseline());
            let ag = b.iter().filter(|t| t.collision.is_some()).count();
            out.push((ag, t, sd));
        }
    }
    out.sort_by(|a, b| b.0.cmp(&a.0));
    for o in out.iter().take(25) {
        println!("{:?}", o);
    }
}
