//! The minimum time of one state: the fewest Euler steps after which some control sequence
//! has `d < r` before any collision (reach time `t_{M-1}`, the evaluation's rule): from the
//! fewest steps any start reaches in, counts 1, 2, 4, ... fewer until one is infeasible, then
//! bisection between it and the feasible one (from zero again when controls found reach below
//! the count judged infeasible); each count decided by minimising the final
//! squared distance by DDP until it falls below `r^2`; then one step fewer tried again with
//! a longer minimisation (the certificate's check).

use super::OptimiserSettings;
use super::adjoint::{ControlProblem, Objective};
use crate::control::protocol::Protocol;
use crate::control::score::reach_time;
use crate::model::vehicle::State;

/// The minimum time found, its controls, and how close one step fewer came.
pub(super) struct MinimumTime {
    /// The reach time (s); the horizon's last node where no start reaches.
    pub time: f64,
    /// The controls that reach (`fallback` where none does).
    pub controls: Vec<f64>,
    /// The least final distance (m) one step sooner, where that check ran.
    pub closest_one_step_sooner: Option<f64>,
}

/// The minimum time from `initial`, from each control sequence of `pool` in turn (`fallback`
/// the controls returned when none reaches).
pub(super) fn minimum_time(
    initial: &State,
    pool: &[Vec<f64>],
    protocol: &Protocol,
    settings: &OptimiserSettings,
    fallback: &[f64],
) -> MinimumTime {
    let grid = &protocol.grid;
    let target = protocol.target;
    // Minimum time: M steps are feasible when some controls bring d(s_M) below the radius
    // before any collision.
    let r2 = protocol.radius * protocol.radius;
    let reach_steps = |u: &[f64]| -> Option<usize> {
        let t = protocol.open_loop(initial, u);
        let stop = t.contact_index().unwrap_or(usize::MAX);
        t.states[1..]
            .iter()
            .enumerate()
            .position(|(k, s)| {
                k + 1 < stop && (s[0] - target[0]).powi(2) + (s[1] - target[1]).powi(2) < r2
            })
            .map(|k| k + 1)
    };
    let mut feasible: Option<(usize, Vec<f64>)> = pool
        .iter()
        .filter_map(|u| reach_steps(u).map(|m| (m, u[..m].to_vec())))
        .min_by_key(|(m, _)| *m);
    // Minimises the final distance after `m` steps from `first` (if any), then each start of
    // `pool` in turn: the first controls that reach within `m` steps, as the steps they reach
    // in and the controls up to there, or the least final distance found.
    let try_steps = |m: usize, first: Option<&[f64]>, iters: u64| {
        let p = ControlProblem::of(protocol, initial, Objective::FinalDistance);
        let mut closest = f64::INFINITY;
        for s in first.into_iter().chain(pool.iter().map(|u| &u[..])) {
            let mut u: Vec<f64> = s.iter().take(m).cloned().collect();
            let last = u.last().copied().unwrap_or(0.0);
            u.resize(m, last);
            let found = p.minimise_ddp(&u, iters, Some(r2 * (1.0 - 1e-9)));
            if let Some(k) = reach_steps(&found.controls).filter(|&k| k <= m) {
                return Ok((k, found.controls[..k].to_vec()));
            }
            closest = closest.min(found.cost.sqrt());
        }
        Err(closest)
    };
    if feasible.is_none() {
        feasible = try_steps(grid.steps, None, settings.reach_iters).ok();
    }
    let mut closest_one_step_sooner = None;
    let (reach_controls, reach) = match feasible {
        None => (fallback.to_vec(), grid.step_time(grid.steps - 1)),
        Some((mut hi, mut hu)) => {
            // Steps down from the feasible count, doubling, until one is infeasible; then
            // bisection between lo (infeasible) and hi (feasible); each count tried from the
            // best controls so far, then from every start.
            let mut lo = 0usize;
            let mut down = 1;
            while hi > down + lo + 1 {
                let m = hi - down;
                match try_steps(m, Some(&hu), settings.reach_iters) {
                    Ok(found) => {
                        (hi, hu) = found;
                        down *= 2;
                    }
                    Err(_) => {
                        lo = m;
                        break;
                    }
                }
            }
            (hi, hu) = bisect(lo, (hi, hu), |m, hu| {
                try_steps(m, Some(hu), settings.reach_iters).ok()
            });
            // The check: one step fewer, minimised for longer; taken while it succeeds.
            while hi > 1 {
                match try_steps(hi - 1, Some(&hu), settings.polish_iters) {
                    Ok(found) => (hi, hu) = found,
                    Err(d) => {
                        closest_one_step_sooner = Some(d);
                        break;
                    }
                }
            }
            let t = reach_time(
                &protocol.open_loop(initial, &hu),
                target,
                protocol.radius,
                &crate::control::simulate::TimeGrid {
                    steps: hu.len().max(1),
                    ..*grid
                },
            );
            (hu, t)
        }
    };
    MinimumTime {
        time: reach,
        controls: reach_controls,
        closest_one_step_sooner,
    }
}

/// Bisection of the step count between `lo` (judged infeasible) and the feasible `best = (hi,
/// controls)`: `attempt(m, controls)` tries `m` steps from the best controls so far and gives
/// the steps they reach in and the controls, or `None`. Returns the least feasible count found
/// and its controls. Controls found may reach sooner than asked, even below `lo` (the judgement
/// of `lo` was the starts', not the problem's); the bracket then goes back down from zero.
fn bisect<C>(
    mut lo: usize,
    best: (usize, C),
    mut attempt: impl FnMut(usize, &C) -> Option<(usize, C)>,
) -> (usize, C) {
    let (mut hi, mut controls) = best;
    while hi > lo + 1 {
        let mid = (lo + hi) / 2;
        match attempt(mid, &controls) {
            Some(found) => {
                (hi, controls) = found;
                if hi < lo {
                    lo = 0;
                }
            }
            None => lo = mid,
        }
    }
    (hi, controls)
}

#[cfg(test)]
mod tests {
    use super::bisect;

    /// Counts from 46 steps reach in as many; controls tried for 36 to 45 steps reach in 12;
    /// 12 and 13 steps reach; nothing else does. From 35 judged infeasible and 50 feasible, the
    /// bisection finds the 12 below the bracket and ends at it, having tried each count once at
    /// most (a bracket that turned over would try one count for ever).
    #[test]
    fn a_count_found_below_the_infeasible_one_sends_the_bisection_down() {
        let mut tried = Vec::new();
        let (steps, controls) = bisect(35, (50, "start"), |m, _| {
            tried.push(m);
            assert!(tried.len() < 20, "{tried:?}");
            match m {
                36..=45 => Some((12, "sooner")),
                12 | 13 | 46.. => Some((m, "as asked")),
                _ => None,
            }
        });
        assert_eq!((steps, controls), (12, "sooner"));
        assert_eq!(tried, [42, 6, 9, 10, 11]);
        // Where the problem is monotone the bisection is the plain one.
        let (steps, _) = bisect(0, (100, ()), |m, _| (m >= 37).then_some((m, ())));
        assert_eq!(steps, 37);
    }
}
