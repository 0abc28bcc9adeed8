//! `plan`: one closed-loop trajectory of a policy from the vehicle's state, as a table (time,
//! state, control, distance, running cost so far) with its reach time and surrogate cost.

use crate::control::policy::Policy;
use crate::control::simulate::Trajectory;
use crate::control::{protocol::Protocol, score::surrogate_cost};
use crate::model::vehicle::{State, distance_to};

/// A planned trajectory and what it scores.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Times `t_0 .. t_N` of the evaluation grid.
    pub times: Vec<f64>,
    /// States and controls.
    pub trajectory: Trajectory,
    /// The running cost integrated up to each node by the trapezoid rule,
    /// `C_k = C_{k-1} + (L(s_{k-1}) + L(s_k)) (t_k - t_{k-1}) / 2`.
    pub cost_so_far: Vec<f64>,
    /// The surrogate cost of the whole trajectory (Simpson's rule, as `evaluate` scores it).
    pub surrogate_cost: f64,
    /// The step time at which `d < radius` first holds after a step (`None`: not within the
    /// horizon).
    pub reach_time: Option<f64>,
    /// The target radius of the reach rule (m).
    pub radius: f64,
    /// The horizon (s).
    pub horizon: f64,
    /// The target point (m).
    pub target: [f64; 2],
}

/// The trajectory of `policy` from `from` under `protocol`.
pub fn plan(from: &State, protocol: &Protocol, policy: &dyn Policy) -> Plan {
    let trajectory = protocol.rollout(&[*from], policy).remove(0);
    let times = protocol.grid.nodes();
    let mut cost_so_far = Vec::with_capacity(times.len());
    let mut acc = 0.0;
    for (k, s) in trajectory.states.iter().enumerate() {
        if k > 0 {
            let (a, b) = (
                protocol.cost.at(&trajectory.states[k - 1], protocol.target),
                protocol.cost.at(s, protocol.target),
            );
            acc += 0.5 * (a + b) * (times[k] - times[k - 1]);
        }
        cost_so_far.push(acc);
    }
    let reached = trajectory.states[1..]
        .iter()
        .position(|s| protocol.minimum_time().reached(s));
    Plan {
        target: protocol.target,
        surrogate_cost: surrogate_cost(
            &trajectory,
            &protocol.cost,
            protocol.target,
            &protocol.grid,
        ),
        reach_time: reached.map(|k| protocol.grid.step_time(k)),
        radius: protocol.radius,
        horizon: protocol.grid.horizon,
        times,
        trajectory,
        cost_so_far,
    }
}

impl Plan {
    /// The table as CSV: `t,x,y,vx,vy,theta,distance,cost_so_far` (no control at the last node).
    pub fn csv(&self) -> String {
        let mut out = String::from("t,x,y,vx,vy,theta,distance,cost_so_far\n");
        for (k, s) in self.trajectory.states.iter().enumerate() {
            let th = self
                .trajectory
                .controls
                .get(k)
                .map_or(String::new(), |u| format!("{u:.6}"));
            out.push_str(&format!(
                "{:.10},{:.6},{:.6},{:.6},{:.6},{th},{:.6},{:.6}\n",
                self.times[k],
                s[0],
                s[1],
                s[2],
                s[3],
                distance_to(s, self.target),
                self.cost_so_far[k]
            ));
        }
        out
    }

    /// One line: the reach time (or that the target is not reached) and the surrogate cost.
    pub fn summary(&self) -> String {
        let reach = match (self.reach_time, self.trajectory.collision) {
            (Some(t), _) => format!("reaches d < {} m at t = {t:.2} s", self.radius),
            (None, Some(k)) => format!(
                "collides with an obstacle at t = {:.2} s and stops there",
                self.times[k + 1]
            ),
            (None, None) => format!(
                "does not reach d < {} m within {} s",
                self.radius, self.horizon
            ),
        };
        format!(
            "{reach}; surrogate cost {:.4} (Simpson)",
            self.surrogate_cost
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::policy::Baseline;
    use crate::model::disturbance::Disturbance;
    use crate::model::vehicle::Dynamics;

    /// From rest at 3 m with no disturbance and no friction, full thrust towards the origin
    /// covers `t^2 / 2` metres by time `t` (Euler, position from the old velocity:
    /// `dt^2 k (k - 1) / 2` after `k` steps), so `d < 0.5` first holds after the step `k` with
    /// `k (k - 1) > 2.5 / (0.01^2 / 2) = 50,000`, `k = 225` (224 x 223 = 49,952): the step
    /// that starts at `t_224 = 2.24 s`. The running sum of the cost ends near the Simpson total.
    #[test]
    fn plan_of_the_baseline_from_rest_reaches_when_the_closed_form_says() {
        let protocol = Protocol::paper(Dynamics {
            friction: 0.0,
            ..Dynamics::new(Disturbance::None)
        });
        let p = plan(&[3.0, 0.0, 0.0, 0.0], &protocol, &Baseline::default());
        let t = p.reach_time.expect("reached");
        assert!((t - 2.24).abs() < 1e-9, "{t}");
        assert!(p.summary().starts_with("reaches d < 0.5 m at t = 2.24 s"));
        let csv = p.csv();
        assert_eq!(csv.lines().count(), 1 + 1001);
        assert!(
            csv.lines()
                .nth(1)
                .unwrap()
                .starts_with("0.0000000001,3.000000,0.000000")
        );
        let last = *p.cost_so_far.last().unwrap();
        assert!(
            (last - p.surrogate_cost).abs() < 1e-3,
            "{last} vs {}",
            p.surrogate_cost
        );
    }
}
