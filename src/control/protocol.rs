//! The evaluation protocol (Section 4 and the authors' code, `reference/README.md`): what a
//! closed-loop run is scored on, its dynamics, target, reach radius, time grid and obstacles.

use crate::control::policy::{Baseline, Policy};
use crate::control::score::{reach_time, surrogate_cost};
use crate::control::simulate::{TimeGrid, Trajectory, rollout, simulate_controls_among};
use crate::model::obstacle::{Obstacle, Point, containing};
use crate::model::problem::{MinimumTimeProblem, RunningCost};
use crate::model::vehicle::{Dynamics, State};
use crate::{Error, Result};
use std::path::Path;

/// What an evaluation scores: the problem's reach rule and the authors' surrogate cost in the
/// problem's units, `tanh((d - d_th) / L)` with `L` the problem's length scale
/// ([`crate::model::scales::Scales`]) and `d` the distance to the target, whatever cost the
/// network was trained on (so results stay comparable with the paper's tables, where `L = 1 m`,
/// `d_th = 0.5 m`), on the problem's dynamics, obstacles and time grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Protocol {
    /// Vehicle and disturbance.
    pub dynamics: Dynamics,
    /// The target point (m).
    pub target: Point,
    /// Running cost of the score (the authors': `k = 1`, `d_th = 0.5`).
    pub cost: RunningCost,
    /// Target radius of the reach rule (0.5 m).
    pub radius: f64,
    /// Time grid.
    pub grid: TimeGrid,
    /// Regions a trajectory may not touch.
    pub obstacles: Vec<Obstacle>,
}

impl Protocol {
    /// The open-loop `controls` from `initial` on the protocol's dynamics, obstacles and time
    /// grid ([`simulate_controls_among`]: stopped at the first contact).
    pub fn open_loop(&self, initial: &State, controls: &[f64]) -> Trajectory {
        simulate_controls_among(
            initial,
            controls,
            &self.dynamics,
            &self.obstacles,
            self.grid.t0,
            self.grid.dt,
        )
    }

    /// The forecast's land among the obstacles, if any.
    pub fn land(&self) -> Option<&crate::model::gridded::land::LandMap> {
        crate::model::obstacle::land(&self.obstacles)
    }

    /// The forecast's longitude/latitude map, if the field is a forecast that has one.
    pub fn map(&self) -> Option<&crate::model::gridded::GeoMapping> {
        self.dynamics.disturbance.gridded()?.mapping.as_ref().ok()
    }

    /// Reads initial states from `path` ([`read_initial_states_mapped`]: `x,y` in metres, or
    /// `lon,lat` through this problem's forecast map) and checks them for this problem.
    pub fn read_initial_states(&self, path: &std::path::Path) -> crate::Result<Vec<State>> {
        let (states, lines) =
            crate::control::states_csv::read_initial_states_mapped(path, self.map())?;
        self.check_initial_states(&states, &lines, path)?;
        Ok(states)
    }

    /// The authors' protocol for the given dynamics.
    pub fn paper(dynamics: Dynamics) -> Self {
        Protocol {
            dynamics,
            target: [0.0, 0.0],
            cost: RunningCost::default(),
            radius: 0.5,
            grid: TimeGrid::default(),
            obstacles: Vec::new(),
        }
    }

    /// The protocol of a run's problem: its dynamics, target and radius, its time step and
    /// horizon, its obstacles, and the score `tanh((d - d_th) / L)`.
    pub fn of(config: &crate::config::Config) -> Self {
        let p = &config.problem;
        Protocol {
            dynamics: config.dynamics(),
            target: p.target,
            cost: RunningCost {
                gain: 1.0 / config.scales().length,
                threshold: p.distance_threshold,
                blend: 0.0,
            },
            radius: p.target_radius,
            grid: TimeGrid::of(p.horizon, p.time_step),
            obstacles: config.obstacles(),
        }
    }

    /// The problem's length scale `L` (m): the score's cost is `tanh((d - d_th) / L)`.
    pub fn length_scale(&self) -> f64 {
        1.0 / self.cost.gain
    }

    /// The obstacle guard of this problem with look-ahead `lookahead` (s) and drift allowance
    /// `drift` (m/s) among its obstacles, on its grid's time step and horizon, standing down
    /// within the target radius; `None` without
    /// obstacles or look-ahead ([`crate::control::guard::ObstacleGuard::new`]).
    pub fn guard(
        &self,
        lookahead: f64,
        drift: f64,
    ) -> Option<crate::control::guard::ObstacleGuard> {
        crate::control::guard::ObstacleGuard::new(
            self.dynamics.clone(),
            self.obstacles.clone(),
            self.target,
            lookahead,
            drift,
            self.grid.dt,
            self.grid.horizon,
        )
        .map(|g| g.arrived_within(self.radius))
    }

    /// The baseline of this problem: accelerate towards its target.
    pub fn baseline(&self) -> Baseline {
        Baseline::towards(self.target)
    }

    /// Closed-loop trajectories of `policy` from every initial state, on this problem's grid,
    /// among its obstacles.
    pub fn rollout(&self, initial: &[State], policy: &dyn Policy) -> Vec<Trajectory> {
        rollout(initial, &self.dynamics, &self.obstacles, policy, &self.grid)
    }

    /// The minimum-time problem scored.
    pub fn minimum_time(&self) -> MinimumTimeProblem {
        MinimumTimeProblem {
            dynamics: self.dynamics.clone(),
            target: self.target,
            radius: self.radius,
        }
    }

    /// Surrogate cost and reach time of one trajectory.
    pub fn score(&self, trajectory: &Trajectory) -> (f64, f64) {
        (
            surrogate_cost(trajectory, &self.cost, self.target, &self.grid),
            reach_time(trajectory, self.target, self.radius, &self.grid),
        )
    }

    /// Surrogate costs and reach times of trajectories.
    pub fn scores(&self, trajectories: &[Trajectory]) -> (Vec<f64>, Vec<f64>) {
        trajectories.iter().map(|t| self.score(t)).unzip()
    }

    /// Refuses initial states inside an obstacle, naming their CSV lines (`lines[i]` is state
    /// `i`'s line in `origin`).
    pub fn check_initial_states(
        &self,
        states: &[State],
        lines: &[usize],
        origin: &Path,
    ) -> Result<()> {
        if self.dynamics.is_kinematic()
            && let Some(i) = states.iter().position(|s| s[2] != 0.0 || s[3] != 0.0)
        {
            return Err(Error::Csv {
                path: origin.to_path_buf(),
                line: lines.get(i).copied().unwrap_or(i + 2),
                message: "the state has a velocity (vx, vy), but the model's vehicle is kinematic: its state is (x, y); give a file with the columns x,y (or vx = vy = 0)".into(),
            });
        }
        let inside: Vec<(usize, usize)> = states
            .iter()
            .enumerate()
            .filter_map(|(i, s)| containing(&self.obstacles, [s[0], s[1]]).map(|o| (i, o)))
            .collect();
        let Some(&(first, _)) = inside.first() else {
            return Ok(());
        };
        let list: Vec<String> = inside
            .iter()
            .take(10)
            .map(|&(i, o)| {
                format!(
                    "line {} (in obstacle {o})",
                    lines.get(i).copied().unwrap_or(i + 2)
                )
            })
            .collect();
        Err(Error::Csv {
            path: origin.to_path_buf(),
            line: lines.get(first).copied().unwrap_or(first + 2),
            message: format!(
                "{} initial state(s) lie inside an obstacle (problem.obstacles): {}{}; remove or move them",
                inside.len(),
                list.join(", "),
                if inside.len() > 10 { ", ..." } else { "" }
            ),
        })
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::states_csv::parse_initial_states_with_lines;

    /// Initial states inside an obstacle are refused with their lines.
    #[test]
    fn initial_states_inside_obstacles_are_refused_by_line() {
        let mut p = Protocol::paper(Dynamics::new(crate::model::disturbance::Disturbance::None));
        p.obstacles = vec![Obstacle::Circle {
            centre: [3.0, 0.0],
            radius: 1.0,
        }];
        let (states, lines) = parse_initial_states_with_lines(
            "x,y,vx,vy\n0,0,0,0\n\n3.5,0,0,0\n",
            Path::new("s.csv"),
        )
        .unwrap();
        assert_eq!(lines, vec![2, 4]);
        let e = p
            .check_initial_states(&states, &lines, Path::new("s.csv"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.csv:4") && e.contains("line 4 (in obstacle 0)"),
            "{e}"
        );
        p.check_initial_states(&states[..1], &lines[..1], Path::new("s.csv"))
            .unwrap();
    }
}
