//! Differential dynamic programming (Mayne and Jacobson; regularised as in Tassa, Erez and
//! Todorov 2012) on a [`ControlProblem`]: second-order steps at a cost linear in the horizon.
//!
//! With `s_{k+1} = F(s_k, u_k) = s_k + dt (f(s_k, t_k) + g e(u_k))`, `e(u) = (cos u, sin u)` on
//! the control's pair, the backward pass carries a quadratic model `(V_s, V_ss)` of the cost to
//! go from the last node to the first:
//!
//! ```text
//! A = I + dt df/ds,   b = dF/du = dt g (-sin u, cos u),   c = d2F/du2 = -dt g e(u)
//! Q_s  = l_s + A^T V_s                  Q_u  = b . V_s
//! Q_ss = l_ss + A^T V_ss A              Q_us = b^T V_ss A
//! Q_uu = b^T V_ss b + max(c . V_s, 0)
//! k = -Q_u / R,   K = -Q_us / R,   R = max(Q_uu, 0.05 S, |Q_u| / 0.5) + mu S
//! V_s  = Q_s + K (Q_uu k + Q_u) + Q_us^T k
//! V_ss = Q_ss + Q_uu K K^T + K Q_us + Q_us^T K^T
//! ```
//!
//! `l`: the node's term with its convexified Hessian ([`ControlProblem::node`]); `S = b^T V_ss
//! b + dt g |V_s|` bounds `|Q_uu|`. The model is kept convex (a Gauss-Newton DDP): the
//! running cost's negative radial curvature and the drift's own curvature `V_s . d2f/ds2` are
//! left out, and the control's `c . V_s` (what makes `Q_uu` positive without a control cost,
//! `dt g |V_s|` at the Hamiltonian's minimum) only where it is positive; so `V_ss` stays
//! positive semi-definite and no gain runs away. `R` takes at most 0.5 rad per step (a trust
//! region where the model is flat, as on the saturated cost far from the target). The
//! forward pass rolls `u_k + alpha k_k + K_k (s_k - s_k(nominal))` out from the first state
//! with `alpha` halved until the cost falls by at least a tenth of the model's prediction
//! `-(alpha sum k Q_u + alpha^2 / 2 sum k^2 Q_uu)` (the first `alpha` is the last accepted
//! one, doubled up to 1 when it was accepted at once); the scale-free `mu` grows tenfold when
//! no step is accepted and shrinks tenfold after one is.

use super::adjoint::{ControlProblem, Node};
use crate::model::vehicle::State;

/// The largest change of one control in one step (rad).
const MAX_STEP: f64 = 0.5;

/// The end of one [`ControlProblem::minimise_ddp`].
#[derive(Debug, Clone, PartialEq)]
pub struct Descended {
    /// The controls (one per step), never worse than the start.
    pub controls: Vec<f64>,
    /// Their objective.
    pub cost: f64,
    /// The iterations run (accepted steps).
    pub iterations: u64,
}

/// The nominal trajectory, its nodes' terms and its cost.
struct Nominal {
    controls: Vec<f64>,
    states: Vec<State>,
    nodes: Vec<Node>,
    cost: f64,
}

/// A backward pass's gains and the model's predicted reduction terms.
struct Gains {
    /// Feed-forward `k_k`.
    feed: Vec<f64>,
    /// Feedback `K_k`.
    feedback: Vec<[f64; 4]>,
    /// `sum_k k_k Q_u,k` and `sum_k k_k^2 Q_uu,k / 2`.
    predicted: [f64; 2],
}

impl ControlProblem {
    /// The states from the first one under `controls`, their nodes' terms, and the objective.
    fn roll(&self, controls: Vec<f64>) -> Nominal {
        self.rollout(controls.len(), |k, _| controls[k])
    }

    /// The trajectory of `n` controls `control(k, s_k)` from the first state.
    fn rollout(&self, n: usize, mut control: impl FnMut(usize, &State) -> f64) -> Nominal {
        let mut controls = Vec::with_capacity(n);
        let mut states = Vec::with_capacity(n + 1);
        let mut nodes = Vec::with_capacity(n + 1);
        let mut s = self.initial;
        for k in 0..n {
            states.push(s);
            nodes.push(self.node(k, &s, n));
            let u = control(k, &s);
            controls.push(u);
            s = self
                .dynamics
                .euler_step(&s, self.t0 + k as f64 * self.dt, u, self.dt);
        }
        states.push(s);
        nodes.push(self.node(n, &s, n));
        let cost = nodes.iter().map(|n| n.j).sum();
        Nominal {
            controls,
            states,
            nodes,
            cost,
        }
    }

    /// The backward pass about `nominal` with regularisation `mu`; `None` where the model is
    /// not finite.
    fn backward(&self, nominal: &Nominal, mu: f64) -> Option<Gains> {
        let n = nominal.controls.len();
        let dt = self.dt;
        let (gain, c) = (self.dynamics.control_gain(), self.dynamics.control_index());
        let Node {
            g: mut vs,
            h: mut vss,
            ..
        } = nominal.nodes[n];
        let mut feed = vec![0.0; n];
        let mut feedback = vec![[0.0; 4]; n];
        let mut predicted = [0.0; 2];
        for k in (0..n).rev() {
            let s = &nominal.states[k];
            let u = nominal.controls[k];
            let (sin, cos) = u.sin_cos();
            let jac = self.dynamics.drift_jacobian(s, self.t0 + k as f64 * dt);
            // A = I + dt J.
            let a: [[f64; 4]; 4] = std::array::from_fn(|i| {
                std::array::from_fn(|j| f64::from(u8::from(i == j)) + dt * jac[i][j])
            });
            let node = &nominal.nodes[k];
            let (b0, b1) = (-dt * gain * sin, dt * gain * cos);
            // V_ss b (only the pair c of b is nonzero) and V_ss A.
            let vb: [f64; 4] = std::array::from_fn(|i| vss[i][c] * b0 + vss[i][c + 1] * b1);
            let va: [[f64; 4]; 4] = std::array::from_fn(|i| {
                std::array::from_fn(|j| (0..4).map(|r| vss[i][r] * a[r][j]).sum())
            });
            let qu = b0 * vs[c] + b1 * vs[c + 1];
            let cv = -dt * gain * (cos * vs[c] + sin * vs[c + 1]);
            let quu = b0 * vb[c] + b1 * vb[c + 1] + cv.max(0.0);
            let qus: [f64; 4] = std::array::from_fn(|j| b0 * va[c][j] + b1 * va[c + 1][j]);
            let qs: [f64; 4] =
                std::array::from_fn(|i| node.g[i] + (0..4).map(|r| a[r][i] * vs[r]).sum::<f64>());
            let qss: [[f64; 4]; 4] = std::array::from_fn(|i| {
                std::array::from_fn(|j| {
                    node.h[i][j] + (0..4).map(|r| a[r][i] * va[r][j]).sum::<f64>()
                })
            });
            // S, at least |Q_uu|.
            let scale = dt * gain * (vs[c] * vs[c] + vs[c + 1] * vs[c + 1]).sqrt()
                + (b0 * vb[c] + b1 * vb[c + 1]).abs();
            let reg = quu.max(0.05 * scale).max(qu.abs() / MAX_STEP) + mu * scale;
            // A control the cost to go does not see (the dynamic vehicle's last one) keeps
            // its value.
            let (kf, kb) = if scale == 0.0 {
                (0.0, [0.0; 4])
            } else if reg.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                return None;
            } else {
                (-qu / reg, std::array::from_fn(|j| -qus[j] / reg))
            };
            predicted[0] += kf * qu;
            predicted[1] += 0.5 * kf * kf * quu;
            let along = quu * kf + qu;
            vs = std::array::from_fn(|i| qs[i] + kb[i] * along + qus[i] * kf);
            vss = std::array::from_fn(|i| {
                std::array::from_fn(|j| {
                    qss[i][j] + quu * kb[i] * kb[j] + kb[i] * qus[j] + qus[i] * kb[j]
                })
            });
            for i in 0..4 {
                for j in 0..i {
                    let m = 0.5 * (vss[i][j] + vss[j][i]);
                    vss[i][j] = m;
                    vss[j][i] = m;
                }
            }
            feed[k] = kf;
            feedback[k] = kb;
        }
        Some(Gains {
            feed,
            feedback,
            predicted,
        })
    }

    /// The rolled-out trajectory of the gains at step size `alpha` about `nominal`.
    fn forward(&self, nominal: &Nominal, gains: &Gains, alpha: f64) -> Nominal {
        self.rollout(nominal.controls.len(), |k, s| {
            let kb = &gains.feedback[k];
            let at = &nominal.states[k];
            nominal.controls[k]
                + alpha * gains.feed[k]
                + (0..4).map(|i| kb[i] * (s[i] - at[i])).sum::<f64>()
        })
    }

    /// DDP from `start` (see the module docs) until the model predicts a gain below
    /// `1e-13 (1 + |J|)`, `target` is reached, or `max_iters` iterations (accepted steps) have
    /// run.
    pub fn minimise_ddp(&self, start: &[f64], max_iters: u64, target: Option<f64>) -> Descended {
        let mut nominal = self.roll(start.to_vec());
        let mut mu = 0.0;
        let mut iters = 0;
        let mut last: f64 = 1.0;
        let reached = |j: f64| target.is_some_and(|t| j <= t);
        while iters < max_iters && !reached(nominal.cost) && nominal.cost.is_finite() {
            let Some(gains) = self.backward(&nominal, mu) else {
                break;
            };
            let [p1, p2] = gains.predicted;
            if -(p1 + p2) < 1e-13 * (1.0 + nominal.cost.abs()) {
                break;
            }
            let mut accepted = None;
            let mut alpha = last;
            for tries in 0..12 {
                let trial = self.forward(&nominal, &gains, alpha);
                let expected = -(alpha * p1 + alpha * alpha * p2);
                if trial.cost.is_finite() && nominal.cost - trial.cost >= 0.1 * expected {
                    // The next iteration tries this step, or twice it after a first try.
                    last = if tries == 0 {
                        (2.0 * alpha).min(1.0)
                    } else {
                        alpha
                    };
                    accepted = Some(trial);
                    break;
                }
                alpha *= 0.5;
            }
            match accepted {
                Some(t) => {
                    nominal = t;
                    iters += 1;
                    mu *= 0.1;
                    if mu < 1e-12 {
                        mu = 0.0;
                    }
                }
                None => {
                    mu = (10.0 * mu).max(1e-6);
                    if mu > 1e8 {
                        break;
                    }
                }
            }
        }
        Descended {
            controls: nominal.controls,
            cost: nominal.cost,
            iterations: iters,
        }
    }
}

#[cfg(test)]
mod tests;
