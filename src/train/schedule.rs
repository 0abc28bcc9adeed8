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

/// The earliest time of the interior points of step `k` (0-based) for the time box
/// `[t_min, t_max]`: with a curriculum of `n` steps, `t_max - (t_max - t_min) min(k + 1, n) / n`
/// (the window opens backwards from `t_max`, never empty); `t_min` otherwise.
pub fn earliest_time(training: &TrainingConfig, k: u64, [t_min, t_max]: [f64; 2]) -> f64 {
    match training.time_curriculum {
        Some(n) if n > 0 && k + 1 < n => t_max - (t_max - t_min) * (k + 1) as f64 / n as f64,
        _ => t_min,
    }
}

/// The share `s_k` of the position box (about the target) that the interior points of step `k`
/// (0-based) are drawn in, for the initial share `s0`: with a curriculum of `n` steps,
/// `s_k = s0 + (1 - s0) min(k + 1, n) / n`; 1 otherwise
/// ([`crate::config::TrainingConfig::space_curriculum`]).
pub fn box_share(training: &TrainingConfig, k: u64, s0: f64) -> f64 {
    match training.space_curriculum {
        Some(n) if n > 0 && k + 1 < n => s0 + (1.0 - s0) * (k + 1) as f64 / n as f64,
        _ => 1.0,
    }
}

/// The position box `[[x0, x1], [y0, y1]]` shrunk about `target` by the share `s`:
/// `target + s (box - target)`.
pub fn shrunk_box(position_box: [[f64; 2]; 2], target: [f64; 2], s: f64) -> [[f64; 2]; 2] {
    std::array::from_fn(|i| position_box[i].map(|v| target[i] + s * (v - target[i])))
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
        && shorter.time_curriculum == longer.time_curriculum
        && shorter.space_curriculum == longer.space_curriculum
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

    /// The space curriculum by hand: from 0.1 over 4 steps, 0.325, 0.55, 0.775, then 1; the
    /// box `[-20, 20]^2` about the target (1, 2) at share 0.25 is `[-4.25, 5.75] x [-3.5, 6.5]`.
    #[test]
    fn space_curriculum_widens_the_box_about_the_target() {
        let mut t = TrainingConfig {
            space_curriculum: Some(4),
            ..TrainingConfig::default()
        };
        let got: Vec<f64> = (0..6).map(|k| box_share(&t, k, 0.1)).collect();
        for (g, w) in got.iter().zip([0.325, 0.55, 0.775, 1.0, 1.0, 1.0]) {
            assert!((g - w).abs() < 1e-15, "{got:?}");
        }
        let b = shrunk_box([[-20.0, 20.0], [-20.0, 20.0]], [1.0, 2.0], 0.25);
        assert_eq!(b, [[-4.25, 5.75], [-3.5, 6.5]]);
        t.space_curriculum = None;
        assert_eq!(box_share(&t, 0, 0.1), 1.0);
        let other = TrainingConfig {
            space_curriculum: Some(5),
            ..t
        };
        assert!(!is_prefix(&t, &other, 0));
    }

    /// The window by hand: `[-1, 10]` over 4 steps opens to 7.25, 4.5, 1.75, then -1.
    #[test]
    fn time_curriculum_opens_backwards_then_holds() {
        let mut t = TrainingConfig {
            time_curriculum: Some(4),
            ..TrainingConfig::default()
        };
        let at: Vec<f64> = (0..7).map(|k| earliest_time(&t, k, [-1.0, 10.0])).collect();
        assert_eq!(at, [7.25, 4.5, 1.75, -1.0, -1.0, -1.0, -1.0]);
        t.time_curriculum = None;
        assert_eq!(earliest_time(&t, 0, [-1.0, 10.0]), -1.0);
        let mut other = t;
        other.time_curriculum = Some(4);
        assert!(!is_prefix(&t, &other, 1));
        assert!(is_prefix(&other, &other, 1));
    }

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
