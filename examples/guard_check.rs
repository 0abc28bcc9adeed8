//! Check of the obstacle guard (`control::guard`): a model's controller without the guard,
//! with it (a blocked control turns to the clear heading ending nearest the target through the
//! water, as `DgmPolicy` does) and with the network's value as that choice's cost-to-go,
//! beside the baseline with and without the guard, on a set of start states: reaches,
//! groundings and mean reach time, and per state (`index,policy,aground,reach`) to standard
//! output after the summary lines.
//!
//! `cargo run --release --example guard_check -- MODEL STATES H [CAPTURE]` (`H` the
//! look-ahead in s; `CAPTURE` replaces the model's capture radius, m, 0: none).
use auv_dgm::control::guard::ObstacleGuard;
use auv_dgm::control::loaded::load_model;
use auv_dgm::control::policy::{Baseline, Capture, DgmPolicy, Policy};
use auv_dgm::control::states_csv::read_initial_states;
use auv_dgm::model::vehicle::State;
use std::path::Path;

/// The baseline kept clear by the guard (its cost-to-go the distance to the target, through
/// the water where there is land).
struct GuardedBaseline {
    baseline: Baseline,
    guard: ObstacleGuard,
}

impl Policy for GuardedBaseline {
    fn name(&self) -> &str {
        "baseline+guard"
    }
    fn controls(&self, states: &[State], time: f64, out: &mut [f64]) {
        for (o, s) in out.iter_mut().zip(states) {
            *o = self.guard.steer(s, time, self.baseline.control(s));
        }
    }
}

/// A DGM policy kept clear by the guard with its own value as the cost-to-go of a blocked
/// control's choice ([`ObstacleGuard::steer_by`]).
struct ValueGuarded<'a> {
    policy: &'a DgmPolicy,
    guard: ObstacleGuard,
}

impl Policy for ValueGuarded<'_> {
    fn name(&self) -> &str {
        "dgm+value-guard"
    }
    fn controls(&self, states: &[State], time: f64, out: &mut [f64]) {
        self.policy.controls(states, time, out);
        for (o, s) in out.iter_mut().zip(states) {
            *o = self
                .guard
                .steer_by(s, time, *o, |ends, t| self.policy.values(ends, t));
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        return Err("usage: guard_check MODEL STATES H [CAPTURE]".into());
    }
    let model = load_model(Path::new(&args[1]), None)?;
    let states = read_initial_states(Path::new(&args[2]))?;
    let h: f64 = args[3].parse()?;
    let p = &model.protocol;
    let mut policy = model.policy.clone();
    if let Some(r) = args.get(4) {
        let radius: f64 = r.parse()?;
        policy = policy.with_capture((radius > 0.0).then_some(Capture {
            target: p.target,
            radius,
        }));
    }
    let guard = p
        .guard(h, 0.0)
        .ok_or("the model's problem has no obstacles to guard against")?;
    let bare = policy.clone().with_guard(None);
    let guarded = policy.with_guard(Some(guard.clone()));
    let baseline = p.baseline();
    let guarded_baseline = GuardedBaseline {
        baseline,
        guard: guard.clone(),
    };
    let value_guarded = ValueGuarded {
        policy: &bare,
        guard,
    };
    let policies: [(&str, &dyn Policy); 5] = [
        ("dgm", &bare),
        ("dgm+guard", &guarded),
        ("dgm+value-guard", &value_guarded),
        ("baseline", &baseline),
        ("baseline+guard", &guarded_baseline),
    ];
    let cap = p.grid.horizon - p.grid.dt;
    let mut rows = Vec::new();
    for (name, pol) in policies {
        let tr = p.rollout(&states, pol);
        let (_, reach) = p.scores(&tr);
        let aground = tr.iter().filter(|t| t.collision.is_some()).count();
        let reached = reach.iter().filter(|&&r| r < cap).count();
        let mean = reach.iter().sum::<f64>() / reach.len() as f64;
        println!(
            "{name}: reaches {reached} of {}, aground {aground}, mean reach {mean:.0} s (a start not reached counts the horizon's last step)",
            states.len()
        );
        for (i, (t, r)) in tr.iter().zip(&reach).enumerate() {
            rows.push(format!(
                "{i},{name},{},{r:.0}",
                u8::from(t.collision.is_some())
            ));
        }
    }
    println!("index,policy,aground,reach");
    println!("{}", rows.join("\n"));
    Ok(())
}
