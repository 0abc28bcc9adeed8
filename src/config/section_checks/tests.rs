use crate::config::{Config, GainRamp, Preset};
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
}

/// Sizes beyond the stated limits and settings that contradict each other are refused by
/// field, before anything is allocated for them.
#[test]
fn limits_and_inconsistencies_are_refused_by_field() {
    let base = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    const HUGE: &str = "1000000000000";
    let starts = format!("{HUGE}\ntrajectory_fraction = 0.2");
    for (field, value, says) in [
        ("sampling.interior_points", HUGE, "at most 10000000"),
        ("sampling.terminal_points", HUGE, "at most"),
        ("sampling.trajectory_starts", starts.as_str(), "at most"),
        ("network.width", "4096", "1024"),
        ("network.layers", "64", "16"),
        ("training.steps", "0", "at least 1"),
        ("controller.capture_radius", "-1.0", "0: no terminal"),
        ("controller.guard_lookahead", "-60.0", ">= 0 s"),
        ("sampling.time", "[-1.0, 5.0]", "cover"),
        ("sampling.time", "[1.0, 10.0]", "cover"),
        ("problem.distance_threshold", "-0.5", ">= 0"),
        ("disturbance.terms", "[]\nkind = \"sum\"", "at least one"),
    ] {
        // `field = value` in its section (a value may add lines of the same section).
        let (section, key) = field.split_once('.').unwrap();
        let text = format!("[{section}]\n{key} = {value}\n");
        let e = crate::config::tests::refusal(&base, &text, "r.toml");
        assert!(
            e.contains("r.toml") && e.contains(field) && e.contains(says),
            "{text}: {e}"
        );
    }
}
