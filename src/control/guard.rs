//! The obstacle guard: a look-ahead that keeps a feedback controller off obstacles and land.
//!
//! A value network smooths the value across a thin skerry or a narrow strait, so its gradient
//! can point through land (docs/currents.md). The guard checks each control before it is
//! applied: the vehicle's path with the heading `theta` held for the look-ahead `H`,
//!
//! `s_{k+1} = s_k + dt (f(s_k, t + k dt) + B(theta))`, `k = 0 .. H / dt - 1`
//!
//! (the simulator's Euler steps, in the controller's own forecast). When that path touches an
//! obstacle, the control becomes, among [`ObstacleGuard::HEADINGS`] evenly spaced headings
//! whose held paths stay clear, the one whose path ends nearest the target,
//! `argmin_theta |p_H(theta) - p_T|` subject to the path keeping clear
//! ([`ObstacleGuard::steer`]; [`ObstacleGuard::steer_by`] takes another cost-to-go, such as
//! the network's value, which measured worse beside the coast where the network blurs it).
//! Where no heading keeps clear, the control is left as it was. A control whose held path is
//! clear is never changed.
use crate::model::obstacle::{Obstacle, first_contact};
use crate::model::vehicle::{Dynamics, State};

/// The look-ahead guard of a controller (`[problem] guard_lookahead`).
#[derive(Debug, Clone)]
pub struct ObstacleGuard {
    /// The dynamics the held paths are simulated in (the controller's forecast).
    dynamics: Dynamics,
    /// The regions to keep clear of (obstacles and the forecast's land).
    obstacles: Vec<Obstacle>,
    /// The time step of the held paths (s).
    dt: f64,
    /// The number of steps of a held path: the look-ahead `H = steps dt`.
    steps: usize,
    /// The horizon `T` (s): the cost-to-go is asked for at `min(t + H, T)`.
    horizon: f64,
    /// The target (m): [`ObstacleGuard::steer`]'s cost-to-go is the distance to it.
    target: [f64; 2],
}

impl ObstacleGuard {
    /// How many evenly spaced headings a blocked control chooses from (every 5 degrees).
    pub const HEADINGS: usize = 72;

    /// The guard of a controller steering for `target` with look-ahead `lookahead` (s, rounded
    /// up to whole steps of `dt`) among `obstacles`; `None` when there is nothing to keep
    /// clear of or no look-ahead (`lookahead <= 0`).
    pub fn new(
        dynamics: Dynamics,
        obstacles: Vec<Obstacle>,
        target: [f64; 2],
        lookahead: f64,
        dt: f64,
        horizon: f64,
    ) -> Option<Self> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if obstacles.is_empty() || !positive(lookahead) || !positive(dt) {
            return None;
        }
        Some(ObstacleGuard {
            dynamics,
            obstacles,
            dt,
            steps: ((lookahead / dt).ceil() as usize).max(1),
            horizon,
            target,
        })
    }

    /// The look-ahead `H` (s): whole steps.
    pub fn lookahead(&self) -> f64 {
        self.steps as f64 * self.dt
    }

    /// The end `s_H` of the path from `(state, time)` with `theta` held, or `None` when one of
    /// its steps touches an obstacle.
    pub fn held(&self, state: &State, time: f64, theta: f64) -> Option<State> {
        let mut s = *state;
        for k in 0..self.steps {
            let next = self
                .dynamics
                .euler_step(&s, time + k as f64 * self.dt, theta, self.dt);
            if first_contact(&self.obstacles, [s[0], s[1]], [next[0], next[1]]).is_some() {
                return None;
            }
            s = next;
        }
        Some(s)
    }

    /// The guarded control at `(state, time)` for the proposed `theta`: `theta` itself when
    /// its held path is clear; otherwise the clear heading whose path ends nearest the
    /// target ([`ObstacleGuard::steer_by`] with the distance to it).
    pub fn steer(&self, state: &State, time: f64, theta: f64) -> f64 {
        let t = self.target;
        self.steer_by(state, time, theta, |ends, _| {
            ends.iter()
                .map(|e| (e[0] - t[0]).hypot(e[1] - t[1]))
                .collect()
        })
    }

    /// The guarded control at `(state, time)` for the proposed `theta`: `theta` itself when
    /// its held path is clear; otherwise the clear heading `2 pi k / HEADINGS` whose path ends
    /// at the least `cost(ends, t + H)` (`cost` gives the cost-to-go of a batch of states at
    /// one time; ties go to the first heading); `theta` when none is clear.
    pub fn steer_by(
        &self,
        state: &State,
        time: f64,
        theta: f64,
        cost: impl Fn(&[State], f64) -> Vec<f64>,
    ) -> f64 {
        if self.held(state, time, theta).is_some() {
            return theta;
        }
        let (headings, ends): (Vec<f64>, Vec<State>) = (0..Self::HEADINGS)
            .filter_map(|k| {
                let h = std::f64::consts::TAU * k as f64 / Self::HEADINGS as f64;
                self.held(state, time, h).map(|e| (h, e))
            })
            .unzip();
        if ends.is_empty() {
            return theta;
        }
        let c = cost(&ends, (time + self.lookahead()).min(self.horizon));
        let best = c.iter().enumerate().fold(
            (0, f64::INFINITY),
            |b, (k, &v)| if v < b.1 { (k, v) } else { b },
        );
        if best.1.is_finite() {
            headings[best.0]
        } else {
            theta
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::disturbance::Disturbance;

    /// A wall across the x axis at x = 5 (0.2 m thick, from y = -1 to 1), a kinematic vehicle
    /// at 1 m/s in still water, look-ahead 2 s, the target (7, 0.5) behind the wall.
    fn wall_guard() -> ObstacleGuard {
        let wall = Obstacle::Polygon {
            vertices: vec![[5.0, -1.0], [5.2, -1.0], [5.2, 1.0], [5.0, 1.0]],
        };
        ObstacleGuard::new(
            Dynamics::kinematic(1.0, Disturbance::None),
            vec![wall],
            [7.0, 0.5],
            2.0,
            0.1,
            10.0,
        )
        .unwrap()
    }

    #[test]
    fn a_clear_control_is_left_alone() {
        let g = wall_guard();
        assert_eq!(g.lookahead(), 2.0);
        // Heading north from (3, 0): the held path ends at (3, 2), clear.
        let theta = std::f64::consts::FRAC_PI_2;
        let e = g.held(&[3.0, 0.0, 0.0, 0.0], 0.0, theta).unwrap();
        assert!((e[0] - 3.0).abs() < 1e-12 && (e[1] - 2.0).abs() < 1e-9);
        let cost = |_: &[State], _: f64| -> Vec<f64> { panic!("not asked for a clear control") };
        assert_eq!(g.steer_by(&[3.0, 0.0, 0.0, 0.0], 0.0, theta, cost), theta);
        assert_eq!(g.steer(&[3.0, 0.0, 0.0, 0.0], 0.0, theta), theta);
    }

    /// Heading east from (3.5, 0) runs into the wall within 2 s (it is 1.5 m away); the guard
    /// picks the clear heading whose path ends nearest the target (7, 0.5) behind it. Worked
    /// out by hand: a heading `h` ends at `(3.5 + 2 cos h, 2 sin h)`; it clears the wall's
    /// corner (5, 1) when `tan h >= 1 / 1.5` (h >= 33.69 deg), and the distance to the target
    /// grows with `h` beyond that, so the choice of the 5-degree fan is 35 degrees. With
    /// another cost-to-go (the distance to (3.5, 2), least straight north) it is 90 degrees,
    /// asked for at `t + H`.
    #[test]
    fn a_blocked_control_turns_to_the_best_clear_heading() {
        let g = wall_guard();
        let s = [3.5, 0.0, 0.0, 0.0];
        assert!(g.held(&s, 0.0, 0.0).is_none());
        let theta = g.steer(&s, 1.0, 0.0);
        assert!(
            (theta - 35f64.to_radians()).abs() < 1e-12,
            "{}",
            theta.to_degrees()
        );
        assert!(g.held(&s, 1.0, theta).is_some());
        // 30 degrees ends inside the wall's shadow: blocked.
        assert!(g.held(&s, 1.0, 30f64.to_radians()).is_none());
        let asked = std::cell::Cell::new(0.0);
        let north = |ends: &[State], t: f64| -> Vec<f64> {
            asked.set(t);
            ends.iter()
                .map(|e| (e[0] - 3.5).hypot(e[1] - 2.0))
                .collect()
        };
        let theta = g.steer_by(&s, 1.0, 0.0, north);
        assert!(
            (theta - 90f64.to_radians()).abs() < 1e-12,
            "{}",
            theta.to_degrees()
        );
        assert_eq!(asked.get(), 3.0);
    }

    /// Boxed in on every side: no heading is clear, and the control is left as it was; no
    /// obstacles or no look-ahead: no guard.
    #[test]
    fn a_boxed_in_vehicle_keeps_its_control_and_no_obstacles_no_guard() {
        // Four discs of radius 0.8 at distance 1 overlap (centres 1.41 m apart): a closed ring.
        let ring: Vec<Obstacle> = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]]
            .into_iter()
            .map(|centre| Obstacle::Circle {
                centre,
                radius: 0.8,
            })
            .collect();
        let d = Dynamics::kinematic(1.0, Disturbance::None);
        let g = ObstacleGuard::new(d.clone(), ring, [5.0, 0.0], 2.0, 0.1, 10.0).unwrap();
        assert_eq!(g.steer(&[0.0, 0.0, 0.0, 0.0], 0.0, 0.3), 0.3);
        assert!(ObstacleGuard::new(d.clone(), Vec::new(), [5.0, 0.0], 2.0, 0.1, 10.0).is_none());
        let wall = wall_guard().obstacles;
        assert!(ObstacleGuard::new(d, wall, [5.0, 0.0], 0.0, 0.1, 10.0).is_none());
    }
}
