//! The pretrained models shipped in `models/` (issues #6.4, #20.1 and #20.2): each loads,
//! carries its preset's recipe (`best`, `surrogate` or `min-time`), its seed and its training
//! time in its metadata, and beats the baseline in closed loop on initial states it was never
//! scored on during development (drawn here with a seed of its own): the surrogate networks on
//! both costs, the minimum-time networks (driven by their level-set controller) on the reach
//! time.

use auv_dgm::checkpoint;
use auv_dgm::config::{Config, Preset};
use auv_dgm::control::policy::DgmPolicy;
use auv_dgm::control::states::paper_initial_states;
use auv_dgm::control::{evaluate::evaluate, protocol::Protocol};
use auv_dgm::model::disturbance::DisturbanceName;
use std::path::Path;

#[test]
fn shipped_models_carry_their_recipe_and_beat_the_baseline() {
    // 40 states drawn as the paper does, with a seed used nowhere else.
    let states = paper_initial_states(40, 4242);
    for (preset, name) in [Preset::Best, Preset::Surrogate, Preset::MinTime]
        .into_iter()
        .flat_map(|p| DisturbanceName::PAPER.map(|n| (p, n)))
    {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(preset.shipped_model(name));
        let loaded = checkpoint::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let config = loaded
            .info
            .config
            .expect("our models carry their configuration");
        // The recipe is exactly the preset for this field, seed 0 (the obstacles' penalty ramp,
        // added to the presets after these networks were trained, changes nothing without
        // obstacles: tests/training.rs, `an_avoidance_ramp_is_inert_without_obstacles`).
        let mut want = Config::preset(preset, name);
        assert!(config.problem.obstacles.is_empty());
        want.training.avoidance_ramp = config.training.avoidance_ramp;
        assert_eq!(config, want, "{name}");
        assert_eq!(loaded.info.step, config.training.steps);
        assert!(loaded.info.seconds > 60.0, "training time recorded");
        assert!(loaded.adam.is_none(), "a model, not a training checkpoint");
        let protocol = Protocol::paper(config.dynamics());
        let policy = DgmPolicy::trained(loaded.net, preset.as_str(), &config);
        assert_eq!(policy.level_set().is_some(), preset == Preset::MinTime);
        let run = evaluate(&states, &protocol, &policy);
        let (s, o) = (&run.evaluation.surrogate, &run.evaluation.original);
        eprintln!(
            "{} {name}: surrogate e {:+.3} (proportion {:.2}), reach time e {:+.3} s ({:.2})",
            preset.as_str(),
            s.e,
            s.improvement_proportion,
            o.e,
            o.improvement_proportion
        );
        if preset == Preset::MinTime {
            // No later than the baseline from at least 90% of the states.
            assert!(
                o.e < 0.0 && o.improvement_proportion >= 0.9,
                "{name}: {o:?}"
            );
        } else {
            assert!(
                s.e < 0.0 && s.improvement_proportion >= 0.7,
                "{name}: {s:?}"
            );
            assert!(o.e < 0.0, "{name}: reach time e {}", o.e);
        }
    }
}
