//! Re-planning as forecasts arrive: the controller of the latest forecast that is ready steers.
//! Forecast `i` is issued at `issue_i` and its controller is ready at `ready_i >= issue_i` (after
//! its re-training); at time `t` the controller `max { i : ready_i <= t }` steers, the first
//! (ready at 0) until the next is ready.

use crate::control::policy::{Memory, Policy};
use crate::model::vehicle::State;

/// Policies taking over from each other at fixed times.
pub struct Switching<'a> {
    /// `(ready time (s), policy)`, by increasing ready time; the first ready at or before the
    /// first step.
    stages: Vec<(f64, &'a dyn Policy)>,
    name: String,
}

impl<'a> Switching<'a> {
    /// The stages by increasing ready time (ties keep the later forecast).
    pub fn new(mut stages: Vec<(f64, &'a dyn Policy)>) -> Self {
        stages.sort_by(|a, b| a.0.total_cmp(&b.0));
        let name = format!("switching ({} controllers)", stages.len());
        Switching { stages, name }
    }

    /// The index of the stage that steers at `time`.
    pub fn stage_at(&self, time: f64) -> usize {
        self.stages
            .iter()
            .rposition(|(ready, _)| *ready <= time)
            .unwrap_or(0)
    }

    /// The ready times.
    pub fn ready_times(&self) -> Vec<f64> {
        self.stages.iter().map(|s| s.0).collect()
    }
}

impl Policy for Switching<'_> {
    fn name(&self) -> &str {
        &self.name
    }

    fn controls(&self, states: &[State], time: f64, out: &mut [f64]) {
        self.stages[self.stage_at(time)]
            .1
            .controls(states, time, out);
    }

    fn controls_with(&self, states: &[State], time: f64, memory: &mut [Memory], out: &mut [f64]) {
        self.stages[self.stage_at(time)]
            .1
            .controls_with(states, time, memory, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Constant(f64);
    impl Policy for Constant {
        fn name(&self) -> &str {
            "constant"
        }
        fn controls(&self, _: &[State], _: f64, out: &mut [f64]) {
            out.fill(self.0);
        }
    }

    /// Forecasts issued at 0, 100 and 200 s, ready 0, 130 and 260 s: the first steers up to
    /// 130 s, the second from 130 s, the third from 260 s.
    #[test]
    fn the_latest_ready_controller_steers() {
        let (a, b, c) = (Constant(1.0), Constant(2.0), Constant(3.0));
        let s = Switching::new(vec![(260.0, &c), (0.0, &a), (130.0, &b)]);
        assert_eq!(s.ready_times(), vec![0.0, 130.0, 260.0]);
        let mut out = [0.0; 2];
        for (t, want) in [
            (0.0, 1.0),
            (129.9, 1.0),
            (130.0, 2.0),
            (259.0, 2.0),
            (260.0, 3.0),
            (1e6, 3.0),
        ] {
            s.controls(&[[0.0; 4]; 2], t, &mut out);
            assert_eq!(out, [want; 2], "t = {t}");
        }
        // Before the first is ready (a start before t = 0): the first.
        assert_eq!(s.stage_at(-5.0), 0);
    }

    /// Remembers the time of its last call and answers with the one before.
    struct Recall;
    impl Policy for Recall {
        fn name(&self) -> &str {
            "recall"
        }
        fn controls(&self, _: &[State], _: f64, out: &mut [f64]) {
            out.fill(-1.0);
        }
        fn controls_with(&self, _: &[State], time: f64, memory: &mut [Memory], out: &mut [f64]) {
            for (o, m) in out.iter_mut().zip(memory) {
                *o = m.deflected.unwrap_or(-1.0);
                m.deflected = Some(time);
            }
        }
    }

    /// The vehicles' memory goes to the controller that steers, and on to the next one.
    #[test]
    fn the_memory_passes_to_the_steering_controller() {
        let (a, b) = (Recall, Recall);
        let s = Switching::new(vec![(0.0, &a), (100.0, &b)]);
        let mut memory = [Memory::default(); 2];
        let mut out = [0.0; 2];
        for (t, want) in [(0.0, -1.0), (50.0, 0.0), (100.0, 50.0), (150.0, 100.0)] {
            s.controls_with(&[[0.0; 4]; 2], t, &mut memory, &mut out);
            assert_eq!(out, [want; 2], "t = {t}");
        }
    }
}
