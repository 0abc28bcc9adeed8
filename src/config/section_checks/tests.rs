use crate::config::{Config, GainRamp, Preset, TrainingConfig};
use crate::model::disturbance::DisturbanceName;

#[test]
fn cost_gain_and_blend_are_validated() {
    let mut c = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    for (gain, blend, field) in [
        (0.0, 0.0, "problem.cost_gain"),
        (f64::NAN, 0.0, "problem.cost_gain"),
        (1.0, -0.5, "problem.cost_blend"),
        (1.0, f64::INFINITY, "problem.cost_blend"),
    ] {
        c.problem.cost_gain = gain;
        c.problem.cost_blend = blend;
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains(field), "{gain} {blend}: {e}");
    }
    c.problem.cost_gain = 14.0;
    c.problem.cost_blend = 0.5;
    c.validate().unwrap();
}

#[test]
fn cost_gain_ramp_is_validated() {
    let mut c = Config::preset(Preset::Best, DisturbanceName::Swirl);
    c.training.cost_gain_ramp = Some(GainRamp {
        from: 0.0,
        steps: 10,
    });
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("training.cost_gain_ramp.from"), "{e}");
    c.training.cost_gain_ramp = Some(GainRamp {
        from: 1.0,
        steps: 0,
    });
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("training.cost_gain_ramp.steps"), "{e}");
    c.training.cost_gain_ramp = Some(GainRamp {
        from: 1.0,
        steps: 10,
    });
    c.validate().unwrap();
    // From TOML, with an unknown field refused.
    let t: TrainingConfig =
        toml::from_str("[cost_gain_ramp]\nfrom = 1.0\nsteps = 40000\n").unwrap();
    assert_eq!(
        t.cost_gain_ramp,
        Some(GainRamp {
            from: 1.0,
            steps: 40_000
        })
    );
    assert!(toml::from_str::<TrainingConfig>("[cost_gain_ramp]\nfrom = 1.0\nstep = 4\n").is_err());
}

/// Sizes beyond the stated limits and settings that contradict each other are refused by
/// field, before anything is allocated for them.
#[test]
fn limits_and_inconsistencies_are_refused_by_field() {
    let base = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    for (text, field, says) in [
        (
            "[sampling]\ninterior_points = 1000000000000\n",
            "sampling.interior_points",
            "at most 10000000",
        ),
        (
            "[sampling]\nterminal_points = 1000000000000\n",
            "sampling.terminal_points",
            "at most",
        ),
        (
            "[sampling]\ntrajectory_fraction = 0.2\ntrajectory_starts = 1000000000000\n",
            "sampling.trajectory_starts",
            "at most",
        ),
        ("[network]\nwidth = 4096\n", "network.width", "1024"),
        ("[network]\nlayers = 64\n", "network.layers", "16"),
        ("[training]\nsteps = 0\n", "training.steps", "at least 1"),
        (
            "[controller]\ncapture_radius = -1.0\n",
            "controller.capture_radius",
            "0: no terminal guidance",
        ),
        (
            "[controller]\nguard_lookahead = -60.0\n",
            "controller.guard_lookahead",
            ">= 0 s",
        ),
        ("[sampling]\ntime = [-1.0, 5.0]\n", "sampling.time", "cover"),
        ("[sampling]\ntime = [1.0, 10.0]\n", "sampling.time", "cover"),
        (
            "[problem]\ndistance_threshold = -0.5\n",
            "problem.distance_threshold",
            ">= 0",
        ),
        (
            "[disturbance]\nkind = \"sum\"\nterms = []\n",
            "disturbance.terms",
            "at least one",
        ),
    ] {
        let e = crate::config::tests::refusal(&base, text, "r.toml");
        assert!(
            e.contains("r.toml") && e.contains(field) && e.contains(says),
            "{text}: {e}"
        );
    }
}
