use super::*;
use crate::model::obstacle::LandTreatment;
use crate::model::problem::TrainingObjective;
use crate::net::Output;

/// The message with which `text`, laid over `base` as the file `file`, is refused.
pub(crate) fn refusal(base: &Config, text: &str, file: &str) -> String {
    Config::overlay_str(base, text, Path::new(file))
        .unwrap_err()
        .to_string()
}

#[test]
fn the_training_cost_is_described_when_changed() {
    let mut c = Config::preset(Preset::Quick, DisturbanceName::Current);
    assert_eq!(c.training_cost_change(), None);
    c.problem.cost_gain = 10.0;
    assert_eq!(
        c.training_cost_change().as_deref(),
        Some("tanh(10 (d - 0.5))")
    );
    c.training.cost_gain_ramp = Some(GainRamp {
        from: 1.0,
        steps: 40_000,
    });
    assert_eq!(
        c.training_cost_change().as_deref(),
        Some(
            "tanh(10 (d - 0.5)), its gain rising geometrically from 1 to 10 over the first 40000 steps"
        )
    );
    c.problem.cost_gain = 1.0;
    c.training.cost_gain_ramp = None;
    c.problem.distance_threshold = 0.3;
    assert_eq!(c.training_cost_change().as_deref(), Some("tanh(d - 0.3)"));
    c.problem.distance_threshold = 0.5;
    c.problem.cost_gain = 14.0;
    c.problem.cost_blend = 0.25;
    assert_eq!(
        c.training_cost_change().as_deref(),
        Some("tanh(14 (d - 0.5)) + 0.25 tanh(d - 0.5)")
    );
    assert_eq!(c.surrogate().cost.blend, 0.25);
}

/// `[training.cost_gain_ramp]` and `[training.avoidance_ramp]` from TOML, an unknown field
/// in either refused; neither is on by default.
#[test]
fn ramps_read_from_toml() {
    let t: TrainingConfig = toml::from_str(
        "[cost_gain_ramp]\nfrom = 1.0\nsteps = 40000\n[avoidance_ramp]\nstart = 6000\nsteps = 10000\n",
    )
    .unwrap();
    let gain = GainRamp {
        from: 1.0,
        steps: 40_000,
    };
    let avoidance = AvoidanceRamp {
        start: 6_000,
        steps: 10_000,
    };
    assert_eq!(
        (t.cost_gain_ramp, t.avoidance_ramp),
        (Some(gain), Some(avoidance))
    );
    for unknown in [
        "[cost_gain_ramp]\nfrom = 1.0\nstep = 4\n",
        "[avoidance_ramp]\nstart = 1\nstep = 4\n",
    ] {
        assert!(
            toml::from_str::<TrainingConfig>(unknown).is_err(),
            "{unknown}"
        );
    }
    let default = TrainingConfig::default();
    assert_eq!(
        (default.cost_gain_ramp, default.avoidance_ramp),
        (None, None)
    );
}

#[test]
fn overlay_changes_only_named_fields() {
    let base = Config::preset(Preset::Quick, DisturbanceName::Current);
    let c = Config::overlay_str(
        &base,
        "seed = 3\n[training]\nsteps = 17\n",
        Path::new("x.toml"),
    )
    .unwrap();
    assert_eq!(c.seed, 3);
    assert_eq!(c.training.steps, 17);
    assert_eq!(c.training.learning_rate, base.training.learning_rate);
    assert_eq!(c.disturbance, base.disturbance);
}

#[test]
fn errors_name_file_line_and_field() {
    let base = Config::preset(Preset::Paper, DisturbanceName::Swirl);
    let e = refusal(&base, "seed = 1\n[training]\nstepz = 3\n", "run.toml");
    assert!(
        e.contains("run.toml") && e.contains("line 3") && e.contains("stepz"),
        "{e}"
    );
    let e = refusal(&base, "[training]\nsteps = \"many\"\n", "run.toml");
    assert!(e.contains("line 2") && e.contains("steps"), "{e}");
    let e = refusal(&base, "[training]\nlearning_rate = -1.0\n", "run.toml");
    assert!(e.contains("training.learning_rate"), "{e}");
    let e = refusal(&base, "[disturbance]\nkind = \"tornado\"\n", "run.toml");
    assert!(e.contains("tornado") && e.contains("line"), "{e}");
}

#[test]
fn output_form_terminal_points_and_averaging_are_checked() {
    let base = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    let p = Path::new("r.toml");
    let tg = "[network.output]\nkind = \"time_to_go\"\n";
    let c =
        Config::overlay_str(&base, &format!("{tg}[sampling]\nterminal_points = 0\n"), p).unwrap();
    assert_eq!(c.network.output.kind, OutputForm::TimeToGo);
    assert_eq!(c.architecture().output, Output::TimeToGo { horizon: 10.0 });
    assert_eq!((c.network.width, c.network.layers), (50, 3));
    // The plain value output needs terminal points.
    let e = refusal(&base, "[sampling]\nterminal_points = 0\n", "r.toml");
    assert!(e.contains("sampling.terminal_points"), "{e}");
    // The output's horizon is the problem's in the network's time unit, always 10: a problem
    // of another horizon carries it along, and no file can set another.
    let other = Config::overlay_str(&base, &format!("{tg}[problem]\nhorizon = 5.0\n"), p).unwrap();
    assert_eq!(
        other.architecture().output,
        Output::TimeToGo { horizon: 10.0 }
    );
    let e = refusal(&base, &format!("{tg}horizon = 10.0\n"), "r.toml");
    assert!(e.contains("horizon") && e.contains("r.toml"), "{e}");
    let e = refusal(&base, "[training]\naverage_decay = 1.0\n", "r.toml");
    assert!(e.contains("training.average_decay"), "{e}");
    for (field, text) in [
        (
            "sampling.near_target_speed",
            "[sampling]\nnear_target_speed = 0.0\n",
        ),
        // The quick preset already puts 10% near the target.
        (
            "sampling.trajectory_fraction",
            "[sampling]\ntrajectory_fraction = 0.95\n",
        ),
        // The quick preset checkpoints every 2,000 steps: not a multiple of 3,000.
        (
            "sampling.trajectory_refresh",
            "[sampling]\ntrajectory_fraction = 0.2\ntrajectory_refresh = 3000\n",
        ),
        (
            "sampling.trajectory_refresh",
            "[sampling]\ntrajectory_fraction = 0.2\ntrajectory_starts = 0\n",
        ),
    ] {
        let e = refusal(&base, text, "r.toml");
        assert!(e.contains(field), "{e}");
    }
    let c = Config::overlay_str(&base, "[sampling]\ntrajectory_fraction = 0.2\n", p).unwrap();
    assert_eq!(c.sampling.trajectory_refresh, 2_000);
    // A decay start needs a rate to decay to (the paper's recipe has none).
    let paper = Config::preset(Preset::Paper, DisturbanceName::Swirl);
    let e = refusal(&paper, "[training]\ndecay_start = 10\n", "r.toml");
    assert!(e.contains("training.decay_start"), "{e}");
}

#[test]
fn best_preset_is_the_quick_recipe_longer_with_slow_near_target_and_on_policy_points_and_a_sharper_cost()
 {
    let q = Config::preset(Preset::Quick, DisturbanceName::Current);
    let b = Config::preset(Preset::Best, DisturbanceName::Current);
    assert_eq!(b.training.steps, 80_000);
    assert_eq!(b.training.final_learning_rate, Some(1e-4));
    assert_eq!(b.training.decay_start, 60_000);
    assert_eq!(b.sampling.near_target_speed, Some(1.0));
    assert_eq!(b.sampling.trajectory_fraction, 0.8);
    assert_eq!(b.sampling.trajectory_refresh, 2_000);
    assert_eq!(b.sampling.trajectory_starts, 64);
    assert_eq!(b.problem.cost_gain, 5.0);
    assert_eq!(
        b.training.cost_gain_ramp,
        Some(GainRamp {
            from: 1.0,
            steps: 40_000
        })
    );
    for (name, k) in [
        (DisturbanceName::Swirl, 20.0),
        (DisturbanceName::Current, 5.0),
        (DisturbanceName::Constant, 20.0),
    ] {
        let p = Config::preset(Preset::Best, name).problem;
        assert_eq!((p.cost_gain, p.cost_blend), (k, 0.1), "{name}");
    }
    // Everything else is the quick preset's.
    let mut same = b.clone();
    same.problem.cost_gain = 1.0;
    same.problem.cost_blend = 0.0;
    same.training.cost_gain_ramp = None;
    same.training.steps = q.training.steps;
    same.training.checkpoint_every = q.training.checkpoint_every;
    same.training.final_learning_rate = q.training.final_learning_rate;
    same.training.decay_start = q.training.decay_start;
    same.sampling.near_target_speed = None;
    same.sampling.trajectory_fraction = 0.0;
    assert_eq!(same, q);
    assert_eq!(Config::from_toml(&b.to_toml(), Path::new("m")).unwrap(), b);
}

/// A mission in a forecast (either vehicle) gets terminal guidance within `3 r`, the
/// obstacle guard's look-ahead of 300 s, a dynamic vehicle the tracking law, and a kinematic
/// vehicle (or the dynamic one under the tracking law) the time-to-go output and the land to
/// the guard, each unless the file names it; a steady field is left as it is, and so is the
/// objective. A dynamic vehicle whose file names `law = "value"` keeps the value output and
/// the land as a boundary.
#[test]
fn a_mission_in_a_forecast_gets_terminal_guidance_and_a_guard() {
    let forecast = Disturbance::unread_forecast();
    let mut c = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    c.problem.target_radius = 400.0;
    let mut kinematic = c.clone();
    kinematic.vehicle.kind = VehicleModel::Kinematic;
    kinematic.vehicle.speed = Some(2.0);
    for steady in [c.clone(), kinematic.clone()] {
        let is_kinematic = steady.vehicle.kinematic_speed().is_some();
        let mut same = steady.clone();
        same.adapt_to_forecast(Named::default());
        assert_eq!(same, steady);
        let mut k = steady.clone();
        k.disturbance = forecast.clone();
        let mut adapted = k.clone();
        adapted.adapt_to_forecast(Named::default());
        assert_eq!(adapted.controller.capture_radius, Some(1200.0));
        assert_eq!(adapted.controller.guard_lookahead, Some(300.0));
        assert_eq!(adapted.problem.objective, TrainingObjective::Surrogate);
        let law = (!is_kinematic).then_some(ControlLaw::Tracking);
        assert_eq!(adapted.controller.law, law);
        assert_eq!(adapted.network.output.kind, OutputForm::TimeToGo);
        assert_eq!(adapted.problem.avoidance.land, LandTreatment::Guard);
        if !is_kinematic {
            let mut own = k.clone();
            own.controller.law = Some(ControlLaw::Value);
            own.adapt_to_forecast(Named::default());
            assert_eq!(own.controller.law, Some(ControlLaw::Value));
            assert_eq!(own.network.output.kind, OutputForm::Value);
            assert_eq!(own.problem.avoidance.land, LandTreatment::Boundary);
            assert_eq!(own.controller.capture_radius, Some(1200.0));
        }
        // Named in the file: the output form and the land treatment stay; the controller's
        // absent settings still get the forecast's.
        let mut named = k.clone();
        named.adapt_to_forecast(Named {
            output: true,
            land: true,
        });
        assert_eq!(named.network, k.network);
        assert_eq!(named.problem, k.problem);
        assert_eq!(named.controller.capture_radius, Some(1200.0));
        assert_eq!(named.controller.guard_drift, Some(FORECAST_GUARD_DRIFT));
        // Set (0: off) they stay as set.
        k.controller.capture_radius = Some(0.0);
        k.controller.guard_lookahead = Some(0.0);
        k.controller.guard_drift = Some(0.0);
        k.controller.law = law;
        let mut kept = k.clone();
        kept.adapt_to_forecast(Named {
            output: true,
            ..Named::default()
        });
        assert_eq!(kept, k);
    }
}

/// Under the tracking law the value is trained on the kinematic mission of the dynamic
/// vehicle's still-water speed `a / kf`: the same configuration a kinematic file of that speed
/// gives, after the forecast rule; the law is refused for a kinematic vehicle and for a field
/// that is not a water velocity, naming the key.
#[test]
fn the_tracking_law_trains_the_kinematic_mission_and_is_checked() {
    let mut c = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    c.problem.target_radius = 500.0;
    c.disturbance = Disturbance::unread_forecast();
    c.vehicle.thrust = 0.02;
    c.vehicle.friction = 0.01;
    let mut kinematic = c.clone();
    kinematic.vehicle.kind = VehicleModel::Kinematic;
    kinematic.vehicle.speed = Some(2.0);
    kinematic.vehicle.thrust = 1.0;
    kinematic.vehicle.friction = 0.5;
    for m in [&mut c, &mut kinematic] {
        m.adapt_to_forecast(Named::default());
    }
    assert!(c.controller.tracks());
    assert_eq!(c.value_config(), kinematic.without_unused());
    assert_ne!(c.value_config(), c);
    assert_eq!(kinematic.value_config(), kinematic);
    c.validate().unwrap();
    let mut wrong = kinematic.clone();
    wrong.controller.law = Some(ControlLaw::Tracking);
    let e = wrong.validate().unwrap_err().to_string();
    assert!(
        e.contains("controller.law") && e.contains("kinematic"),
        "{e}"
    );
    let mut steady = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    steady.controller.law = Some(ControlLaw::Tracking);
    let e = steady.validate().unwrap_err().to_string();
    assert!(e.contains("controller.law") && e.contains("gridded"), "{e}");
    steady.controller.law = Some(ControlLaw::Value);
    steady.validate().unwrap();
}

#[test]
fn controller_settings_scale_with_the_units() {
    let base = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    let set = Config::overlay_str(&base, "[problem]\nhorizon = 12.0\n", Path::new("k.toml"))
        .unwrap()
        .into_inner();
    let sc = set.scales();
    // Lengths by 100 move the capture radius, times by 100 the guard's look-ahead: each read
    // from the file and written back.
    let pick: [fn(&ControllerConfig) -> Option<f64>; 2] =
        [|c| c.capture_radius, |c| c.guard_lookahead];
    for (line, key, moved_to) in [
        ("capture_radius = 1.5", 0, 150.0),
        ("guard_lookahead = 3.0", 1, 300.0),
    ] {
        let guided = Config::overlay_str(
            &set,
            &format!("[controller]\n{line}\n"),
            Path::new("g.toml"),
        )
        .unwrap();
        assert!(guided.to_toml().contains(line));
        let moved = guided.rescaled(
            Scales {
                time: 100.0 * sc.time,
                speed: sc.speed,
                length: 100.0 * sc.length,
            },
            [0.0, 0.0],
        );
        assert!((pick[key](&moved.controller).unwrap() - moved_to).abs() < 1e-9);
    }
}

/// The reach value is refused where its level-set controller or its missing running cost
/// would be wrong (obstacles, on-policy points, the time-to-go output, a forecast), each
/// error naming the field; the preset itself passes.
#[test]
fn reach_value_refuses_what_it_cannot_serve() {
    let m = Config::preset(Preset::MinTime, DisturbanceName::Swirl);
    m.validate().unwrap();
    let mut c = m.clone();
    c.problem.obstacles = vec![crate::model::obstacle::Obstacle::Circle {
        centre: [3.0, 3.0],
        radius: 1.0,
    }];
    let e = c.validate().unwrap_err().to_string();
    assert!(
        e.contains("problem.objective") && e.contains("obstacle"),
        "{e}"
    );
    let mut c = m.clone();
    c.sampling.trajectory_fraction = 0.2;
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("sampling.trajectory_fraction"), "{e}");
    let mut c = m.clone();
    c.network.output.kind = OutputForm::TimeToGo;
    c.sampling.terminal_points = 0;
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("network.output.kind"), "{e}");
    let mut c = m.clone();
    c.disturbance = Disturbance::unread_forecast();
    let e = c.validate().unwrap_err().to_string();
    assert!(e.contains("problem.objective"), "{e}");
    assert!(e.contains("change with time"), "{e}");
}

/// `surrogate` is `best` on the authors' cost; `min-time` is `quick` trained for the reach
/// value, twice as long; both survive TOML and their problems carry the objective and the
/// radius.
#[test]
fn surrogate_and_min_time_presets_are_best_on_other_objectives() {
    for name in [DisturbanceName::Swirl, DisturbanceName::Current] {
        let b = Config::preset(Preset::Best, name);
        let s = Config::preset(Preset::Surrogate, name);
        assert_eq!((s.problem.cost_gain, s.problem.cost_blend), (1.0, 0.0));
        assert_eq!(s.training.cost_gain_ramp, None);
        let mut same = s.clone();
        same.problem.cost_gain = b.problem.cost_gain;
        same.problem.cost_blend = b.problem.cost_blend;
        same.training.cost_gain_ramp = b.training.cost_gain_ramp;
        assert_eq!(same, b, "{name}");
        assert_eq!(s.surrogate().objective, TrainingObjective::Surrogate);
        let q = Config::preset(Preset::Quick, name);
        let m = Config::preset(Preset::MinTime, name);
        assert_eq!(m.problem.objective, TrainingObjective::Reach);
        let steps = if name == DisturbanceName::Swirl {
            108_000
        } else {
            72_000
        };
        assert_eq!(
            (m.training.steps, m.training.decay_start),
            (steps, steps - 16_000)
        );
        let mut same = m.clone();
        same.problem.objective = TrainingObjective::Surrogate;
        same.training.steps = q.training.steps;
        same.training.decay_start = q.training.decay_start;
        assert_eq!(same, q, "{name}");
        let problem = m.surrogate();
        assert_eq!(problem.objective, TrainingObjective::Reach);
        assert_eq!(problem.radius, m.problem.target_radius);
        let text = m.to_toml();
        assert!(text.contains("objective = \"reach\""), "{text}");
        assert_eq!(Config::from_toml(&text, Path::new("m")).unwrap(), m);
        // The surrogate's TOML names no objective (old models' metadata unchanged).
        assert!(!s.to_toml().contains("objective"));
    }
    for p in Preset::ALL {
        assert_eq!(Preset::named(p.as_str()), Some(p), "{}", p.as_str());
    }
    assert_eq!(Preset::named("min_time"), None);
}

/// The command line's settings win over the file's, and a value the checks refuse names
/// the file and the field.
#[test]
fn assemble_lays_file_then_overrides_and_checks_once() {
    let dir = std::env::temp_dir().join(format!("auv_dgm_assemble_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("run.toml");
    std::fs::write(&file, "seed = 4\n[training]\nsteps = 17\n").unwrap();
    let base = Config::preset(Preset::Quick, DisturbanceName::Current);
    let c = Config::assemble(&base, Some(&file), Overrides::default()).unwrap();
    assert_eq!((c.seed, c.training.steps), (4, 17));
    let over = Overrides {
        steps: Some(5),
        seed: Some(9),
        disturbance: Some(Disturbance::preset(DisturbanceName::Swirl)),
    };
    let c = Config::assemble(&base, Some(&file), over).unwrap();
    assert_eq!((c.seed, c.training.steps), (9, 5));
    assert_eq!(c.disturbance, Disturbance::preset(DisturbanceName::Swirl));
    std::fs::write(&file, "[vehicle]\nfriction = -1.0\n").unwrap();
    let e = Config::assemble(&base, Some(&file), Overrides::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("run.toml") && e.contains("vehicle.friction"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The cost's lengths about the target follow the file's target radius (`d_th = r`,
/// `k = 0.5 / r`, near-target disc `4 r`, as the paper's with `r = 0.5`), after the
/// preset is carried into the problem's units; values the file sets itself win; a problem
/// with the paper's proportion (`r = 0.5 L`) is unchanged.
#[test]
fn the_cost_about_the_target_follows_the_target_radius() {
    let base = Config::preset(Preset::Best, DisturbanceName::Swirl);
    let at = |text: &str| {
        Config::assemble_text(
            &base,
            Some((text, Path::new("m.toml"))),
            Overrides::default(),
        )
        .unwrap()
        .into_inner()
    };
    // Paper units, a radius of 0.25: d_th 0.25, k doubled, disc 1 m, the ramp's start doubled.
    let c = at("[problem]\ntarget_radius = 0.25\n");
    assert_eq!(c.problem.distance_threshold, 0.25);
    assert_eq!(c.problem.cost_gain, 2.0 * base.problem.cost_gain);
    assert_eq!(c.sampling.near_target_radius, 1.0);
    let ramp = |c: &Config| c.training.cost_gain_ramp.unwrap().from;
    assert_eq!(ramp(&c), 2.0 * ramp(&base));
    // The file's own gain is kept.
    let c = at("[problem]\ntarget_radius = 0.25\ncost_gain = 3.0\n");
    assert_eq!(
        (c.problem.cost_gain, c.problem.distance_threshold),
        (3.0, 0.25)
    );
    // A kilometre-scale problem (L = 5760 m) with a 500 m disc.
    let c = at(
        "[vehicle]\nkind = \"kinematic\"\nspeed = 2.0\n[problem]\nhorizon = 28800.0\ntime_step = 10.0\ntarget_radius = 500.0\n",
    );
    assert_eq!(c.problem.distance_threshold, 500.0);
    assert!((c.problem.cost_gain - base.problem.cost_gain / 1000.0).abs() < 1e-15);
    assert!((c.sampling.near_target_radius - 2000.0).abs() < 1e-9);
    // The paper's proportion: only the units move.
    let c = at(
        "[problem]\nhorizon = 1000.0\ntime_step = 1.0\ntarget_radius = 50.0\n[vehicle]\nthrust = 0.01\nfriction = 0.005\n",
    );
    assert_eq!(c.problem.distance_threshold, 50.0);
    assert!((c.problem.cost_gain - base.problem.cost_gain / 100.0).abs() < 1e-15);
    assert!((c.sampling.near_target_radius - 200.0).abs() < 1e-9);
}

#[test]
fn round_trips_through_toml() {
    let c = Config::preset(Preset::Quick, DisturbanceName::Constant);
    assert_eq!(Config::from_toml(&c.to_toml(), Path::new("m")).unwrap(), c);
}

#[test]
fn paper_preset_is_the_authors_recipe() {
    let c = Config::preset(Preset::Paper, DisturbanceName::Swirl);
    assert_eq!(c.training.steps, 100_000);
    assert_eq!(c.sampling.interior_points, 10_000);
    assert_eq!(c.sampling.resample_every, 10);
    assert!((c.sampling.time[0] + 1.0).abs() < 1e-9);
    assert_eq!(c.sampling.position, [-20.0, 20.0]);
    assert_eq!(c.sampling.velocity, [-4.0, 4.0]);
    assert_eq!(c.training.learning_rate, 1e-4);
}

/// A stored configuration of the older layout (controller settings under `[problem]`, the
/// output's horizon written out) reads as the current one.
#[test]
fn stored_configurations_of_the_older_layout_still_read() {
    let old = "[problem]\nhorizon = 10.0\ncapture_radius = 1.5\nguard_lookahead = 2.0\n\
               [network.output]\nkind = \"time_to_go\"\nhorizon = 10.0\n";
    let c = Config::from_toml(old, Path::new("m.safetensors")).unwrap();
    assert_eq!(c.controller.capture_radius, Some(1.5));
    assert_eq!(c.controller.guard_lookahead, Some(2.0));
    assert_eq!(c.network.output.kind, OutputForm::TimeToGo);
    let back = Config::from_toml(&c.to_toml(), Path::new("m.safetensors")).unwrap();
    assert_eq!(back, c);
    // A mission file is not upgraded: the key is refused where it stands.
    let base = Config::preset(Preset::Quick, DisturbanceName::Swirl);
    let e = refusal(&base, "[problem]\ncapture_radius = 1.5\n", "a.toml");
    assert!(e.contains("capture_radius") && e.contains("a.toml"), "{e}");
}
