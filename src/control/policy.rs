//! Feedback policies `theta = pi(t, s)`. The simulator only knows this trait, so adding a
//! policy never touches it.

use crate::control::guard::ObstacleGuard;
use crate::control::tracking::Tracking;
use crate::model::problem::{TrainingObjective, optimal_control};
use crate::model::vehicle::{State, distance_to};
use crate::net::lanes::LaneNet;
use crate::net::query::QueryNet;
use crate::net::{DgmNet, Normalisation};

/// A state-feedback control law.
pub trait Policy: Sync {
    /// Short name for tables and legends.
    fn name(&self) -> &str;
    /// Controls `theta` for a batch of states at one time: `out[i] = pi(time, states[i])`.
    fn controls(&self, states: &[State], time: f64, out: &mut [f64]);
    /// [`Policy::controls`] for vehicles that each carry a [`Memory`] from one step to the
    /// next (`memory[i]` for `states[i]`, updated here): what the closed-loop simulation calls.
    /// A memoryless law (the default) ignores it.
    fn controls_with(&self, states: &[State], time: f64, memory: &mut [Memory], out: &mut [f64]) {
        let _ = memory;
        self.controls(states, time, out);
    }
}

/// What a vehicle's controller carries from one step to the next
/// ([`Policy::controls_with`]); a vehicle starts with the default (nothing).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Memory {
    /// The heading the obstacle guard put in place of the proposal at the last step, if it did
    /// ([`ObstacleGuard::steer_remembering`]).
    pub deflected: Option<f64>,
}

/// The paper's baseline, eq. (17): accelerate towards the target,
/// `theta = atan2(y_T - y, x_T - x)` (the paper's target is the origin: `atan2(-y, -x)`).
#[derive(Debug, Clone, Copy, Default)]
pub struct Baseline {
    /// The target point (m).
    pub target: [f64; 2],
}

impl Baseline {
    /// The baseline that heads for `target`.
    pub fn towards(target: [f64; 2]) -> Self {
        Baseline { target }
    }

    /// Its control at one state.
    pub fn control(&self, state: &State) -> f64 {
        (self.target[1] - state[1]).atan2(self.target[0] - state[0])
    }
}

impl Policy for Baseline {
    fn name(&self) -> &str {
        "baseline"
    }
    fn controls(&self, states: &[State], _time: f64, out: &mut [f64]) {
        for (o, s) in out.iter_mut().zip(states) {
            *o = self.control(s);
        }
    }
}

/// The DGM policy, eq. (15): `theta = atan2(-dV/dvy, -dV/dvx)` at `(t, s)` (a kinematic
/// vehicle: `theta = atan2(-dV/dy, -dV/dx)`), with the exact
/// input gradient of the network (no finite differences). Evaluated in f64 through the
/// single-point query path ([`QueryNet`]). The network sees the problem's units
/// ([`Normalisation`]); the gradients returned are in the problem's.
#[derive(Debug, Clone)]
pub struct DgmPolicy {
    /// The value network (private: the query layout is derived from it).
    net: DgmNet<f64>,
    /// Name shown in tables.
    pub label: String,
    /// The network's units.
    normalisation: Normalisation,
    query: QueryNet,
    /// The network laid out for [`DgmPolicy::control_gradients_f32`], made on first use.
    lanes: std::sync::OnceLock<LaneNet>,
    /// The input index `j` of the pair the control acts on: 3 (`vx, vy`: the dynamic vehicle)
    /// or 1 (`x, y`: the kinematic vehicle).
    control: usize,
    /// Terminal guidance: within `radius` (m) of `target` the control is the baseline's,
    /// straight for the target (`[controller] capture_radius`).
    capture: Option<Capture>,
    /// The look-ahead that keeps the controller off obstacles and land
    /// (`[controller] guard_lookahead`; [`ObstacleGuard`]).
    guard: Option<std::sync::Arc<ObstacleGuard>>,
    /// The level-set controller of a reach value ([`TrainingObjective::Reach`]).
    level_set: Option<LevelSet>,
    /// The tracking law of a dynamic vehicle steered by a kinematic value
    /// (`[controller] law = "tracking"`, [`Tracking`]).
    tracking: Option<Tracking>,
}

/// The level-set controller of a reach value `W` ([`TrainingObjective::Reach`]): at a state
/// `s` it finds the time to go `tau(s) = min { h : W(T - h, s) <= 0 }` (the minimum time to
/// reach the target disc) and applies eq. (15) to `W`'s gradient at `(T - tau(s), s)`,
/// whatever the clock says (the fields it serves do not change with time). `tau` is found on
/// a grid of `h` in steps of [`LevelSet::SCAN`] from 0 to `T - t_min` (the network's earliest
/// trained time), then by bisection to [`LevelSet::BISECTIONS`] halvings; where `W > 0` on
/// the whole grid (the disc out of reach within the trained times) it takes `h = T - t_min`,
/// the control that ends nearest the disc. In the disc (`tau = 0`) it reads `W` at the longest
/// time to go instead: the control that ends deepest in the disc, holding station there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelSet {
    /// The horizon `T` (s).
    pub horizon: f64,
    /// The earliest time the network was trained on (s): the longest time to go it knows is
    /// `T - earliest`.
    pub earliest: f64,
}

impl LevelSet {
    /// The longest time to go the network knows, `T - t_min` (s).
    pub fn longest(&self) -> f64 {
        self.horizon - self.earliest
    }

    /// The scan's step in the time to go (s).
    pub const SCAN: f64 = 0.25;
    /// Halvings of the scan's bracket.
    pub const BISECTIONS: usize = 10;
    /// Times to go per batch of the scan (it stops at the first block with a zero).
    pub const BLOCK: usize = 8;
}

/// The terminal guidance of a [`DgmPolicy`]: `theta = atan2(y_T - y, x_T - x)` where
/// `|p - p_T| < radius`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capture {
    /// The target (m).
    pub target: [f64; 2],
    /// The distance (m) within which the policy heads straight for it.
    pub radius: f64,
}

impl DgmPolicy {
    /// A policy from a network that takes the problem's quantities as they are (the paper's
    /// problem, the authors' networks).
    pub fn new(net: DgmNet<f64>, label: impl Into<String>) -> Self {
        Self::normalised(net, label, Normalisation::IDENTITY)
    }

    /// A policy from a network trained in the units `normalisation`.
    pub fn normalised(
        net: DgmNet<f64>,
        label: impl Into<String>,
        normalisation: Normalisation,
    ) -> Self {
        DgmPolicy {
            query: QueryNet::new(&net),
            lanes: std::sync::OnceLock::new(),
            net,
            label: label.into(),
            normalisation,
            control: 3,
            capture: None,
            guard: None,
            level_set: None,
            tracking: None,
        }
    }

    /// The policy of a network trained on `config`'s problem: its units and its vehicle (the
    /// control from `dV/d(vx, vy)` for the dynamic vehicle, from `dV/d(x, y)` for the
    /// kinematic one), its terminal guidance (`[controller] capture_radius`) and its obstacle
    /// guard (`[controller] guard_lookahead`, among the problem's obstacles and land, in its
    /// forecast). Under the tracking law (`[controller] law = "tracking"`) all of these are
    /// those of the kinematic vehicle whose value the network is ([`Config::value_config`]),
    /// and the dynamic vehicle's thrust tracks the velocity that vehicle's heading asks for
    /// ([`Tracking`]).
    ///
    /// [`Config::value_config`]: crate::config::Config::value_config
    pub fn trained(
        net: DgmNet<f64>,
        label: impl Into<String>,
        mission: &crate::config::Config,
    ) -> Self {
        let tracking = (mission.controller.tracks()).then(|| Tracking::of(mission.dynamics()));
        let config = &mission.value_config();
        let mut p = Self::normalised(net, label, config.normalisation());
        p.control = 1 + config.dynamics().control_index();
        p.capture = config.controller.capture().map(|radius| Capture {
            target: config.problem.target,
            radius,
        });
        p.tracking = tracking;
        let guard = config.controller.lookahead().and_then(|h| {
            ObstacleGuard::new(
                config.dynamics(),
                config.obstacles(),
                config.problem.target,
                h,
                config.controller.drift(),
                config.problem.time_step,
                config.problem.horizon,
            )
            .map(|g| g.arrived_within(config.problem.target_radius))
        });
        p.level_set = (config.problem.objective == TrainingObjective::Reach).then_some(LevelSet {
            horizon: config.problem.horizon,
            earliest: config.sampling.time[0],
        });
        p.with_guard(guard)
    }

    /// Its tracking law, if a dynamic vehicle is steered by its kinematic value.
    pub fn tracking(&self) -> Option<&Tracking> {
        self.tracking.as_ref()
    }

    /// Its level-set controller, if its value is a reach value.
    pub fn level_set(&self) -> Option<LevelSet> {
        self.level_set
    }

    /// The times to go `tau(s_i)` of a reach value ([`LevelSet`]): the minimum times to reach
    /// the target disc the network gives (`T - t_min` where it gives none); `None` for a
    /// policy without a level set.
    pub fn reach_times(&self, states: &[State]) -> Option<Vec<f64>> {
        let level = self.level_set?;
        let longest = level.longest();
        let n = (longest / LevelSet::SCAN).ceil() as usize;
        let grid: Vec<f64> = (0..=n)
            .map(|k| (k as f64 * LevelSet::SCAN).min(longest))
            .collect();
        // The bracket `[lo, hi]` of each state's first zero: the scan in blocks of times to
        // go, each in one batch over the states whose zero is not found yet (state-major: a
        // state's times to go in a row).
        let mut bracket: Vec<Option<(f64, f64)>> = vec![None; states.len()];
        for start in (0..grid.len()).step_by(LevelSet::BLOCK) {
            let block = start..(start + LevelSet::BLOCK).min(grid.len());
            let open: Vec<usize> = (0..states.len())
                .filter(|&i| bracket[i].is_none())
                .collect();
            if open.is_empty() {
                break;
            }
            let grid = &grid;
            let (pairs, times): (Vec<State>, Vec<f64>) = (open.iter())
                .flat_map(|&i| {
                    let s = states[i];
                    block.clone().map(move |k| (s, level.horizon - grid[k]))
                })
                .unzip();
            let w = self.values_at(&pairs, &times);
            for (&i, row) in open.iter().zip(w.chunks(block.len())) {
                if let Some(j) = row.iter().position(|v| *v <= 0.0) {
                    let k = block.start + j;
                    bracket[i] = Some((grid[k.saturating_sub(1)], grid[k]));
                }
            }
        }
        // Bisection of the brackets not already at 0 (`hi` keeps `W <= 0`).
        let idx: Vec<usize> = (0..states.len())
            .filter(|&i| bracket[i].is_some_and(|(_, hi)| hi > 0.0))
            .collect();
        let sub: Vec<State> = idx.iter().map(|&i| states[i]).collect();
        for _ in 0..LevelSet::BISECTIONS {
            let mid: Vec<f64> = (idx.iter())
                .map(|&i| bracket[i].map_or(0.0, |(lo, hi)| 0.5 * (lo + hi)))
                .collect();
            let times: Vec<f64> = mid.iter().map(|m| level.horizon - m).collect();
            for ((&i, m), w) in idx.iter().zip(mid).zip(self.values_at(&sub, &times)) {
                if let Some((lo, hi)) = bracket[i].as_mut() {
                    if w <= 0.0 {
                        *hi = m;
                    } else {
                        *lo = m;
                    }
                }
            }
        }
        Some(
            bracket
                .iter()
                .map(|b| b.map_or(longest, |(_, hi)| hi))
                .collect(),
        )
    }

    /// The policy with terminal guidance `capture` (or none).
    pub fn with_capture(mut self, capture: Option<Capture>) -> Self {
        self.capture = capture;
        self
    }

    /// Its terminal guidance, if any.
    pub fn capture(&self) -> Option<Capture> {
        self.capture
    }

    /// The policy with the obstacle guard `guard` (or none); under the tracking law, holding
    /// its whole look-ahead ([`ObstacleGuard::whole_lookahead_only`]).
    pub fn with_guard(mut self, guard: Option<ObstacleGuard>) -> Self {
        let tracks = self.tracking.is_some();
        self.guard = guard
            .map(|g| if tracks { g.whole_lookahead_only() } else { g })
            .map(std::sync::Arc::new);
        self
    }

    /// Its obstacle guard, if any.
    pub fn guard(&self) -> Option<&ObstacleGuard> {
        self.guard.as_deref()
    }

    /// Applies the terminal guidance and then the obstacle guard to controls `out` computed
    /// from the value's gradient at `states`, each at its own time (`times.len() ==
    /// states.len()`) or all at one (`times.len() == 1`): within the capture radius, `out[i]`
    /// becomes the baseline's heading for the target; a control whose held path would touch
    /// an obstacle becomes the clear heading whose path ends nearest the target
    /// ([`ObstacleGuard::steer`]); under the tracking law the heading so found is the kinematic
    /// vehicle's, and `out[i]` becomes the dynamic vehicle's thrust direction that tracks it
    /// ([`Tracking::thrust_heading`]). Every path that turns gradients into controls ends here.
    pub fn guide(&self, states: &[State], times: &[f64], out: &mut [f64]) {
        self.guide_remembering(
            states,
            times,
            &mut vec![Memory::default(); states.len()],
            out,
        );
    }

    /// [`DgmPolicy::guide`] for vehicles that carry a [`Memory`] (`memory[i]` for `states[i]`):
    /// the guard does not let a proposal turn back into its last deflection
    /// ([`ObstacleGuard::steer_remembering`]).
    pub fn guide_remembering(
        &self,
        states: &[State],
        times: &[f64],
        memory: &mut [Memory],
        out: &mut [f64],
    ) {
        if let Some(c) = self.capture {
            let baseline = Baseline::towards(c.target);
            for (o, s) in out.iter_mut().zip(states) {
                if self.captured(s) {
                    *o = baseline.control(s);
                }
            }
        }
        let time = |i: usize| if times.len() == 1 { times[0] } else { times[i] };
        if let Some(g) = &self.guard {
            for (i, ((o, s), m)) in out.iter_mut().zip(states).zip(memory).enumerate() {
                *o = g.steer_remembering(s, time(i), *o, &mut m.deflected);
            }
        }
        if let Some(t) = &self.tracking {
            for (i, (o, s)) in out.iter_mut().zip(states).enumerate() {
                *o = t.thrust_heading(s, time(i), *o);
            }
        }
    }

    /// The input index `j` of the pair `(X_j, X_{j+1})` the control acts on (3 or 1).
    pub fn control_pair(&self) -> usize {
        self.control
    }

    /// The value network.
    pub fn net(&self) -> &DgmNet<f64> {
        &self.net
    }

    /// The network's units.
    pub fn normalisation(&self) -> &Normalisation {
        &self.normalisation
    }

    /// The state the value is read at: `state`, or for a kinematic value its position only
    /// (`vx = vy = 0`: the velocity of a dynamic vehicle under the tracking law is not the
    /// value's).
    fn value_state(&self, state: &State) -> State {
        if self.control == 1 {
            [state[0], state[1], 0.0, 0.0]
        } else {
            *state
        }
    }

    /// The network's input for `(state, time)`: the time and state in its units.
    fn network_input(&self, state: &State, time: f64) -> (State, f64) {
        let z = self.normalisation.input(&self.value_state(state), time);
        ([z[1], z[2], z[3], z[4]], z[0])
    }

    /// `V(t, s)` for a batch of states at one time (the batched f64 engine).
    pub fn values(&self, states: &[State], time: f64) -> Vec<f64> {
        self.values_at(states, &[time])
    }

    /// `V(t_i, s_i)` for a batch of states, each at its own time (`times.len() ==
    /// states.len()`) or all at one (`times.len() == 1`), through the batched f64 engine.
    pub fn values_at(&self, states: &[State], times: &[f64]) -> Vec<f64> {
        let time = |i: usize| if times.len() == 1 { times[0] } else { times[i] };
        let x: Vec<f64> = (states.iter().enumerate())
            .flat_map(|(i, s)| self.normalisation.input(&self.value_state(s), time(i)))
            .collect();
        crate::net::engine::values(&self.net, &x)
            .into_iter()
            .map(|v| self.normalisation.value * v)
            .collect()
    }

    /// `V(t_i, s_i)` and its gradient `dV/d(t, x, y, vx, vy)` in the problem's units for a
    /// batch of states, each at its own time (`times.len() == states.len()`) or all at one
    /// (`times.len() == 1`), through the f64 query path ([`QueryNet`]; in parallel for large
    /// batches). By the chain rule through [`Normalisation`],
    /// `dV/dX_i = (value / scale_i) dN/dz_i` and `V = value N` (a kinematic vehicle's
    /// `dV/dvx = dV/dvy = 0`: its state has no velocity).
    ///
    /// # Panics
    /// When `times` has neither one entry nor one per state (a caller's bug; the Python
    /// bindings check the shapes first).
    pub fn values_and_gradients(
        &self,
        states: &[State],
        times: &[f64],
    ) -> Vec<(f64, [f64; crate::net::INPUTS])> {
        use rayon::prelude::*;
        assert!(
            times.len() == 1 || times.len() == states.len(),
            "{} times for {} states",
            times.len(),
            states.len()
        );
        let n = &self.normalisation;
        let mut f: [f64; crate::net::INPUTS] = std::array::from_fn(|i| n.value / n.scale[i]);
        if self.control == 1 {
            // A kinematic vehicle's state has no velocity (its network's velocity inputs are
            // always 0, their weights untrained): the value does not depend on one.
            f[3] = 0.0;
            f[4] = 0.0;
        }
        let time = |i: usize| if times.len() == 1 { times[0] } else { times[i] };
        let part = |start: usize, chunk: &[State]| -> Vec<(f64, [f64; crate::net::INPUTS])> {
            let mut ws = self.query.workspace();
            chunk
                .iter()
                .enumerate()
                .map(|(k, s)| {
                    let (z, tz) = self.network_input(s, time(start + k));
                    let (v, g) = self.query.value_and_gradient(&z, tz, &mut ws);
                    (n.value * v, std::array::from_fn(|i| f[i] * g[i]))
                })
                .collect()
        };
        const PARALLEL_FROM: usize = 512;
        const CHUNK: usize = 256;
        if states.len() < PARALLEL_FROM {
            part(0, states)
        } else {
            states
                .par_chunks(CHUNK)
                .enumerate()
                .flat_map_iter(|(c, chunk)| part(c * CHUNK, chunk))
                .collect()
        }
    }

    /// The gradient on the control's pair for a batch of states at one time:
    /// `(dV/dvx, dV/dvy)` (dynamic) or `(dV/dx, dV/dy)` (kinematic), the part of
    /// [`DgmPolicy::values_and_gradients`] the control is made of.
    pub fn control_gradients(&self, states: &[State], time: f64) -> Vec<[f64; 2]> {
        let j = self.control;
        self.values_and_gradients(states, &[time])
            .into_iter()
            .map(|(_, g)| [g[j], g[j + 1]])
            .collect()
    }

    /// The controls `theta = pi(time, s_i)` for throughput work (control maps, many queries):
    /// eq. (15) on [`DgmPolicy::control_gradients_f32`] and then [`DgmPolicy::guide`]; a reach
    /// value's level-set controller answers from the f64 path ([`Policy::controls`]), since it
    /// reads the value at each state's own time to go.
    pub fn controls_fast(&self, states: &[State], time: f64) -> Vec<f64> {
        let mut out = vec![0.0; states.len()];
        if self.level_set.is_some() {
            self.controls(states, time, &mut out);
            return out;
        }
        for (o, g) in out.iter_mut().zip(self.control_gradients_f32(states, time)) {
            *o = optimal_control(g[0], g[1]);
        }
        self.guide(states, &[time], &mut out);
        out
    }

    /// [`DgmPolicy::control_gradients`] in f32, with the states on the SIMD lanes
    /// ([`LaneNet`]: blocks of 64 states, in parallel): several times the throughput of the
    /// f64 path for large batches, with f32 rounding (relative error of order `1e-6` in the
    /// gradient). For throughput work (value maps, many candidate states, the control maps of
    /// the report); `evaluate`, `plan` and the tables stay on the f64 path, which reproduces
    /// the authors' numbers. The lanes accumulate the velocity rows only: a kinematic
    /// vehicle's policy answers from the f64 path.
    pub fn control_gradients_f32(&self, states: &[State], time: f64) -> Vec<[f64; 2]> {
        if self.control != 3 {
            return self.control_gradients(states, time);
        }
        let n = &self.normalisation;
        let f = n.value / n.scale[3];
        let lanes = self.lanes.get_or_init(|| LaneNet::new(&self.net));
        let z: Vec<State> = states
            .iter()
            .map(|s| self.network_input(s, time).0)
            .collect();
        lanes
            .velocity_gradients(&z, n.time(time))
            .into_iter()
            .map(|g| [f * g[0], f * g[1]])
            .collect()
    }
}

impl Policy for DgmPolicy {
    fn name(&self) -> &str {
        &self.label
    }
    /// `theta = atan2(-V_j+1, -V_j)` (eq. 15); within the capture radius, the baseline's
    /// heading straight for the target; kept clear of obstacles by the guard
    /// ([`DgmPolicy::guide`]).
    fn controls(&self, states: &[State], time: f64, out: &mut [f64]) {
        self.controls_with(
            states,
            time,
            &mut vec![Memory::default(); states.len()],
            out,
        );
    }
    /// [`Policy::controls`], the guard remembering each vehicle's last deflection
    /// ([`DgmPolicy::guide_remembering`]).
    fn controls_with(&self, states: &[State], time: f64, memory: &mut [Memory], out: &mut [f64]) {
        // Within the capture radius the terminal guidance decides: the network is asked for
        // the other states only.
        if states.iter().any(|s| self.captured(s)) {
            let asked: Vec<usize> = (0..states.len())
                .filter(|&i| !self.captured(&states[i]))
                .collect();
            let some: Vec<State> = asked.iter().map(|&i| states[i]).collect();
            let mut theirs = vec![0.0; some.len()];
            self.network_controls(&some, time, &mut theirs);
            for (&i, &o) in asked.iter().zip(&theirs) {
                out[i] = o;
            }
        } else {
            self.network_controls(states, time, out);
        }
        self.guide_remembering(states, &[time], memory, out);
    }
}

impl DgmPolicy {
    /// Whether the terminal guidance steers at `state` (within the capture radius).
    fn captured(&self, state: &State) -> bool {
        (self.capture).is_some_and(|c| distance_to(state, c.target) < c.radius)
    }

    /// Eq. (15) at every state, before [`DgmPolicy::guide`]: from the value's gradient at
    /// `time`, or for a reach value at each state's own time to go.
    fn network_controls(&self, states: &[State], time: f64, out: &mut [f64]) {
        if let (Some(level), Some(tau)) = (self.level_set, self.reach_times(states)) {
            // In the disc (no time to go) the longest time to go: the control that ends
            // deepest in it, holding station.
            let times: Vec<f64> = (tau.iter())
                .map(|&h| level.horizon - if h == 0.0 { level.longest() } else { h })
                .collect();
            let j = self.control;
            for (o, (_, g)) in out
                .iter_mut()
                .zip(self.values_and_gradients(states, &times))
            {
                *o = optimal_control(g[j], g[j + 1]);
            }
        } else {
            for (o, g) in out.iter_mut().zip(self.control_gradients(states, time)) {
                *o = optimal_control(g[0], g[1]);
            }
        }
    }
}

#[cfg(test)]
mod tests;
