//! The schedules of a run: the learning rate, the running cost's gain and the obstacles' penalty
//! weight at every step, and
//! which runs are the beginning of which (what `train --resume` with a new `[training]` table
//! may continue).

use crate::config::TrainingConfig;

/// The learning rate of step `k` (0-based): `lr` before `k0 = decay_start`, then the
/// exponential decay `lr_k = lr (final / lr)^((k - k0) / (steps - 1 - k0))` when
/// `final_learning_rate` is set (constant otherwise, and for runs of at most `k0 + 1` steps).
pub fn learning_rate(training: &TrainingConfig, k: u64) -> f64 {
    let t = training;
    match t.final_learning_rate {
        Some(f) if t.steps > t.decay_start + 1 && k >= t.decay_start => {
            let span = (t.steps - 1 - t.decay_start) as f64;
            t.learning_rate * (f / t.learning_rate).powf((k - t.decay_start) as f64 / span)
        }
        _ => t.learning_rate,
    }
}

/// The running cost's gain for the batches of step `k` (0-based): with a ramp
/// `(from, steps)`, `k_k = from (target / from)^(min(k, steps) / steps)`; `target`
/// (`problem.cost_gain`) otherwise.
pub fn cost_gain(training: &TrainingConfig, k: u64, target: f64) -> f64 {
    match training.cost_gain_ramp {
        Some(r) if r.steps > 0 && k < r.steps => {
            r.from * (target / r.from).powf(k as f64 / r.steps as f64)
        }
        _ => target,
    }
}

/// How much of the obstacles' terms the batches of step `k` (0-based) carry, in `[0, 1]`: with
/// a ramp `(start, steps)`, `a_k = min(1, max(0, k - start) / steps)` (a jump to 1 at `start`
/// when `steps = 0`); 1 otherwise. The penalty weight is `a_k w`
/// ([`crate::config::TrainingConfig::avoidance_ramp`]).
pub fn avoidance_share(training: &TrainingConfig, k: u64) -> f64 {
    match training.avoidance_ramp {
        Some(r) if k < r.start => 0.0,
        Some(r) if k < r.start + r.steps => (k - r.start) as f64 / r.steps as f64,
        _ => 1.0,
    }
}

/// Whether a run of `shorter` that has done `done` steps is also the first `done` steps of a
/// run of `longer`: the same optimiser, precision and gain ramp and the same learning rate at
/// every step so far, with at least as many steps in all (only the schedule ahead and the
/// checkpoint interval may differ).
pub fn is_prefix(shorter: &TrainingConfig, longer: &TrainingConfig, done: u64) -> bool {
    let same_optimiser = shorter.beta1 == longer.beta1
        && shorter.beta2 == longer.beta2
        && shorter.epsilon == longer.epsilon
        && shorter.average_decay == longer.average_decay
        && shorter.precision == longer.precision
        && shorter.cost_gain_ramp == longer.cost_gain_ramp
        && shorter.avoidance_ramp == longer.avoidance_ramp;
    same_optimiser
        && done <= shorter.steps
        && done <= longer.steps
        && (0..done).all(|k| learning_rate(shorter, k) == learning_rate(longer, k))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{AvoidanceRamp, GainRamp};

    /// The ramp's gains against values worked out by hand: `2 (8 / 2)^(k / 4)`.
    #[test]
    fn cost_gain_ramp_is_geometric_then_held() {
        let mut t = TrainingConfig {
            cost_gain_ramp: Some(GainRamp {
                from: 2.0,
                steps: 4,
            }),
            ..TrainingConfig::default()
        };
        let want = [
            2.0,
            2.0 * 2f64.sqrt(),
            4.0,
            4.0 * 2f64.sqrt(),
            8.0,
            8.0,
            8.0,
        ];
        for (k, w) in want.iter().enumerate() {
            let g = cost_gain(&t, k as u64, 8.0);
            assert!((g - w).abs() < 1e-12, "step {k}: {g} vs {w}");
        }
        t.cost_gain_ramp = None;
        assert_eq!(cost_gain(&t, 0, 8.0), 8.0);
    }

    /// The ramp's shares by hand: none for 2 steps, then `(k - 2) / 4` over 4 steps, then 1.
    #[test]
    fn avoidance_ramp_waits_then_rises_linearly() {
        let mut t = TrainingConfig {
            avoidance_ramp: Some(AvoidanceRamp { start: 2, steps: 4 }),
            ..TrainingConfig::default()
        };
        let at: Vec<f64> = (0..9).map(|k| avoidance_share(&t, k)).collect();
        assert_eq!(at, [0.0, 0.0, 0.0, 0.25, 0.5, 0.75, 1.0, 1.0, 1.0]);
        t.avoidance_ramp = Some(AvoidanceRamp { start: 3, steps: 0 });
        let at: Vec<f64> = (0..5).map(|k| avoidance_share(&t, k)).collect();
        assert_eq!(at, [0.0, 0.0, 0.0, 1.0, 1.0]);
        let mut other = t;
        other.avoidance_ramp = None;
        assert_eq!(avoidance_share(&other, 0), 1.0);
        assert!(!is_prefix(&t, &other, 1));
        assert!(is_prefix(&t, &t, 1));
    }

    #[test]
    fn learning_rate_decays_exponentially_to_its_final_value() {
        let mut t = TrainingConfig {
            steps: 101,
            learning_rate: 1e-2,
            ..TrainingConfig::default()
        };
        assert_eq!(learning_rate(&t, 50), 1e-2);
        t.final_learning_rate = Some(1e-4);
        assert!((learning_rate(&t, 0) - 1e-2).abs() < 1e-15);
        assert!((learning_rate(&t, 50) - 1e-3).abs() < 1e-12);
        assert!((learning_rate(&t, 100) - 1e-4).abs() < 1e-15);
        // A late decay: constant up to step 60, then 1e-2 -> 1e-4 over steps 60..=100.
        t.decay_start = 60;
        assert_eq!(learning_rate(&t, 59), 1e-2);
        assert!((learning_rate(&t, 60) - 1e-2).abs() < 1e-15);
        assert!((learning_rate(&t, 80) - 1e-3).abs() < 1e-12);
        assert!((learning_rate(&t, 100) - 1e-4).abs() < 1e-15);
        // A constant-rate run of 60 steps is the start of that one, at any point, but not of
        // a run that decays from the start, nor of one with another optimiser.
        let constant = TrainingConfig {
            steps: 60,
            learning_rate: 1e-2,
            ..TrainingConfig::default()
        };
        assert!(is_prefix(&constant, &t, 60));
        assert!(is_prefix(&constant, &t, 10));
        assert!(!is_prefix(&t, &constant, 61));
        let mut early = t;
        early.decay_start = 0;
        assert!(!is_prefix(&constant, &early, 60));
        assert!(is_prefix(&constant, &early, 1));
        let mut other = t;
        other.beta2 = 0.99;
        assert!(!is_prefix(&constant, &other, 60));
    }

    #[test]
    fn another_gain_ramp_is_another_run() {
        let t = TrainingConfig {
            cost_gain_ramp: Some(GainRamp {
                from: 1.0,
                steps: 10,
            }),
            ..TrainingConfig::default()
        };
        let mut other = t;
        other.cost_gain_ramp = Some(GainRamp {
            from: 1.0,
            steps: 20,
        });
        assert!(!is_prefix(&t, &other, 5), "another ramp is another run");
        assert!(is_prefix(&t, &t, 5));
    }
}
