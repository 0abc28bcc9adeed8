//! Extra starting controls around obstacles: closed-loop detours through a waypoint beside
//! each obstacle, then towards the target.

use crate::control::protocol::Protocol;
use crate::control::simulate::Trajectory;
use crate::model::obstacle::Point;
use crate::model::vehicle::State;

/// Follows the waypoint `via` until within `reach` of it, then heads for the target.
struct ViaPoint {
    via: Point,
    reach: f64,
    target: Point,
}

/// The control sequences of the `keep` best-scoring waypoint detours from `initial` (see the
/// module docs); none without obstacles.
pub(super) fn detour_starts(initial: &State, protocol: &Protocol, keep: usize) -> Vec<Vec<f64>> {
    if protocol.obstacles.is_empty() {
        return Vec::new();
    }
    let l = protocol.length_scale();
    let mut found: Vec<(f64, Vec<f64>)> = Vec::new();
    for o in &protocol.obstacles {
        let [[x0, x1], [y0, y1]] = o.bounding_box();
        for via in [
            [x0 - l, y0 - l],
            [x0 - l, y1 + l],
            [x1 + l, y0 - l],
            [x1 + l, y1 + l],
        ] {
            let p = ViaPoint {
                via,
                reach: l,
                target: protocol.target,
            };
            let (controls, t) = p.run(initial, protocol);
            if t.collision.is_none() {
                found.push((protocol.score(&t).0, controls));
            }
        }
    }
    found.sort_by(|a, b| a.0.total_cmp(&b.0));
    found.into_iter().take(keep).map(|f| f.1).collect()
}

impl ViaPoint {
    /// The closed-loop controls and trajectory on the protocol's grid.
    fn run(&self, initial: &State, protocol: &Protocol) -> (Vec<f64>, Trajectory) {
        let mut s = *initial;
        let mut passed = false;
        let mut controls = Vec::with_capacity(protocol.grid.steps);
        for k in 0..protocol.grid.steps {
            if !passed && (s[0] - self.via[0]).hypot(s[1] - self.via[1]) < self.reach {
                passed = true;
            }
            let aim = if passed { self.target } else { self.via };
            let u = (aim[1] - s[1]).atan2(aim[0] - s[0]);
            controls.push(u);
            s = protocol
                .dynamics
                .euler_step(&s, protocol.grid.step_time(k), u, protocol.grid.dt);
        }
        let t = protocol.open_loop(initial, &controls);
        (controls, t)
    }
}
