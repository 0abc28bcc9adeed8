//! Feedback policies `theta = pi(t, s)`. The simulator only knows this trait, so adding a
//! policy never touches it.

use crate::net::engine::{self, Workspace};
use crate::net::{DgmNet, INPUTS};
use crate::problem::optimal_control;
use crate::vehicle::State;

/// A state-feedback control law.
pub trait Policy: Sync {
    /// Short name for tables and legends.
    fn name(&self) -> &str;
    /// Controls `theta` for a batch of states at one time: `out[i] = pi(time, states[i])`.
    fn controls(&self, states: &[State], time: f64, out: &mut [f64]);
}

/// The paper's baseline, eq. (17): accelerate towards the origin, `theta = atan2(-y, -x)`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Baseline;

impl Policy for Baseline {
    fn name(&self) -> &str {
        "baseline"
    }
    fn controls(&self, states: &[State], _time: f64, out: &mut [f64]) {
        for (o, s) in out.iter_mut().zip(states) {
            *o = (-s[1]).atan2(-s[0]);
        }
    }
}

/// The DGM policy, eq. (15): `theta = atan2(-dV/dvy, -dV/dvx)` at `(t, s)`, with the exact
/// input gradient of the network (no finite differences). Evaluated in f64.
#[derive(Debug, Clone)]
pub struct DgmPolicy {
    /// The value network.
    pub net: DgmNet<f64>,
    /// Name shown in tables.
    pub label: String,
}

impl DgmPolicy {
    /// A policy from a network.
    pub fn new(net: DgmNet<f64>, label: impl Into<String>) -> Self {
        DgmPolicy {
            net,
            label: label.into(),
        }
    }

    /// `(dV/dvx, dV/dvy)` for a batch of states at one time.
    pub fn velocity_gradients(&self, states: &[State], time: f64) -> Vec<[f64; 2]> {
        let mut ws = Workspace::new(&self.net.arch, engine::CHUNK.min(states.len().max(1)));
        let mut out = Vec::with_capacity(states.len());
        let mut x = vec![0.0; ws.cap * INPUTS];
        for chunk in states.chunks(ws.cap) {
            for (i, s) in chunk.iter().enumerate() {
                x[i * INPUTS..(i + 1) * INPUTS].copy_from_slice(&[time, s[0], s[1], s[2], s[3]]);
            }
            let n = chunk.len();
            engine::forward(&self.net, &x, n, &mut ws.fwd);
            engine::input_gradient(&self.net, n, &ws.fwd, &mut ws.bwd);
            for i in 0..n {
                out.push([ws.bwd.gx[i * INPUTS + 3], ws.bwd.gx[i * INPUTS + 4]]);
            }
        }
        out
    }
}

impl Policy for DgmPolicy {
    fn name(&self) -> &str {
        &self.label
    }
    fn controls(&self, states: &[State], time: f64, out: &mut [f64]) {
        for (o, g) in out.iter_mut().zip(self.velocity_gradients(states, time)) {
            *o = optimal_control(g[0], g[1]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn baseline_points_at_the_origin() {
        let mut out = [0.0; 3];
        Baseline.controls(
            &[
                [1.0, 0.0, 0.0, 0.0],
                [0.0, 2.0, 5.0, 5.0],
                [-1.0, -1.0, 0.0, 0.0],
            ],
            0.0,
            &mut out,
        );
        assert!((out[0].abs() - std::f64::consts::PI).abs() < 1e-15);
        assert!((out[1] + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((out[2] - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
    }
}
