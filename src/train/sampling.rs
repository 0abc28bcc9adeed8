//! Training points (DeepXDE style: the sampler is separate from residual, network and trainer).
//!
//! The authors' sampler: interior points uniform over `t in [t_min, t_max]`, `x, y` and
//! `vx, vy` in their ranges; terminal points at `t = T` over the same state box. Batch `k` is
//! drawn from a ChaCha8 stream `k` of the run's seed, so any batch can be drawn again without
//! replaying the others (that is what makes `train --resume` exact).

use crate::config::{Config, SamplingConfig, TargetRegion};
use crate::model::problem::SurrogateProblem;
use crate::model::scales::Scales;
use crate::net::engine::{InteriorBatch, TerminalBatch};
use crate::net::{Normalisation, Real};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Draws the training batches of a run.
#[derive(Debug, Clone)]
pub struct Sampler {
    /// Where and how many points.
    pub config: SamplingConfig,
    /// The problem whose residual coefficients are attached to interior points.
    pub problem: SurrogateProblem,
    /// The run's seed.
    pub seed: u64,
    /// The problem's units (the jitter of on-policy points).
    pub scales: Scales,
    /// The network's units: batches carry inputs and residual coefficients in them.
    pub normalisation: Normalisation,
    /// The box of targets of a conditioned network (each point draws its own target).
    pub region: Option<TargetRegion>,
}

impl Sampler {
    /// The sampler of a run.
    pub fn of(config: &Config) -> Self {
        Sampler {
            config: config.sampling,
            problem: config.surrogate(),
            seed: config.seed,
            scales: config.scales(),
            normalisation: config.normalisation(),
            region: config.problem.target_region,
        }
    }
}

/// A drawn state box point: `(t, x, y, vx, vy)`.
pub type Point = [f64; 5];

impl Sampler {
    fn rng(&self, batch: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x5A17_0000_0000_0000);
        rng.set_stream(batch + 1);
        rng
    }

    fn state(&self, rng: &mut ChaCha8Rng) -> [f64; 4] {
        let c = &self.config;
        let [bx, by] = c.position_box();
        [
            rng.gen_range(bx[0]..bx[1]),
            rng.gen_range(by[0]..by[1]),
            rng.gen_range(c.velocity[0]..c.velocity[1]),
            rng.gen_range(c.velocity[0]..c.velocity[1]),
        ]
    }

    /// A point's target: the problem's, or for a conditioned network one drawn over the
    /// region's targets ([`TargetRegion::draw`]).
    fn target(&self, rng: &mut ChaCha8Rng) -> [f64; 2] {
        match &self.region {
            Some(r) => r.draw(&self.problem.obstacles, rng),
            None => self.problem.target,
        }
    }

    /// A position within `obstacle_band` of an obstacle's boundary (inside or out): an obstacle
    /// drawn uniformly, then a point uniform in its bounding box widened by the band, until one
    /// lies in the band (at most 64 tries; the last is kept).
    fn near_obstacle(&self, rng: &mut ChaCha8Rng) -> [f64; 2] {
        let obstacles = &self.problem.obstacles;
        let o = &obstacles[rng.gen_range(0..obstacles.len())];
        let band = self.config.obstacle_band;
        let [[x0, x1], [y0, y1]] = o.bounding_box();
        let mut p = [0.0; 2];
        for _ in 0..64 {
            p = [
                rng.gen_range(x0 - band..x1 + band),
                rng.gen_range(y0 - band..y1 + band),
            ];
            if o.signed_distance(p).abs() <= band {
                break;
            }
        }
        p
    }

    /// The interior and terminal points of batch `batch`; `pool` holds the trajectory points of
    /// on-policy sampling ([`trajectory_pool`]; without one, those points are drawn like the
    /// others).
    pub fn points(&self, batch: u64, pool: Option<&[Point]>) -> (Vec<Point>, Vec<Point>) {
        let mut rng = self.rng(batch);
        let c = &self.config;
        let near = (c.near_target_fraction * c.interior_points as f64).round() as usize;
        let sc = &self.scales;
        let j = [
            TRAJECTORY_JITTER[0] * sc.time,
            TRAJECTORY_JITTER[1] * sc.length,
            TRAJECTORY_JITTER[2] * sc.speed,
        ];
        let on_policy = match pool {
            Some(p) if !p.is_empty() => {
                (c.trajectory_fraction * c.interior_points as f64).round() as usize
            }
            _ => 0,
        };
        // The first of the box's points go near the obstacles.
        let shares = near + on_policy;
        let near_obstacles = if self.problem.obstacles.is_empty() {
            0
        } else {
            let rest = c.interior_points.saturating_sub(shares);
            (c.obstacle_fraction * rest as f64).round() as usize
        };
        let interior = (0..c.interior_points)
            .map(|i| {
                let target = self.target(&mut rng);
                let t = rng.gen_range(c.time[0]..c.time[1]);
                let mut s = self.state(&mut rng);
                if i < near {
                    // Uniform in the disc: radius R sqrt(u), angle uniform.
                    let r = c.near_target_radius * rng.gen_range(0.0f64..1.0).sqrt();
                    let a = rng.gen_range(0.0..std::f64::consts::TAU);
                    s[0] = target[0] + r * a.cos();
                    s[1] = target[1] + r * a.sin();
                    if let Some(vmax) = c.near_target_speed {
                        let r = vmax * rng.gen_range(0.0f64..1.0).sqrt();
                        let a = rng.gen_range(0.0..std::f64::consts::TAU);
                        s[2] = r * a.cos();
                        s[3] = r * a.sin();
                    }
                } else if i < near + on_policy {
                    let pool = pool.expect("on_policy > 0 only with a pool");
                    let p = pool[rng.gen_range(0..pool.len())];
                    // A pool point before the sampled time window: the same state at a time in it.
                    let t = if p[0] < c.time[0] {
                        t
                    } else {
                        p[0] + rng.gen_range(-j[0]..j[0])
                    };
                    return [
                        t,
                        p[1] + rng.gen_range(-j[1]..j[1]),
                        p[2] + rng.gen_range(-j[1]..j[1]),
                        p[3] + rng.gen_range(-j[2]..j[2]),
                        p[4] + rng.gen_range(-j[2]..j[2]),
                    ];
                } else if i < shares + near_obstacles {
                    [s[0], s[1]] = self.near_obstacle(&mut rng);
                }
                if self.region.is_some() {
                    [s[2], s[3]] = target;
                }
                [t, s[0], s[1], s[2], s[3]]
            })
            .collect();
        let terminal = (0..c.terminal_points)
            .map(|_| {
                let target = self.target(&mut rng);
                let mut s = self.state(&mut rng);
                if self.region.is_some() {
                    [s[2], s[3]] = target;
                }
                [self.problem.horizon, s[0], s[1], s[2], s[3]]
            })
            .collect();
        let (mut interior, mut terminal): (Vec<Point>, Vec<Point>) = (interior, terminal);
        if let Some(land) = self.land_boundary() {
            // Points on land carry the boundary condition, not the residual.
            let (on, off): (Vec<Point>, Vec<Point>) = interior
                .into_iter()
                .partition(|p| land.contains([p[1], p[2]]));
            interior = off;
            terminal.extend(on);
        }
        if self.problem.dynamics.is_kinematic() && self.region.is_none() {
            // A kinematic vehicle's state is (x, y): the velocity slots are 0 (drawn all the
            // same, so the streams of the other coordinates do not depend on the vehicle); a
            // conditioned network's points carry their target there.
            for p in interior.iter_mut().chain(terminal.iter_mut()) {
                p[3] = 0.0;
                p[4] = 0.0;
            }
        }
        (interior, terminal)
    }

    /// A drawn point's state, the units of its input and its target: the point as it is in
    /// the run's units, or for a conditioned network the kinematic state `(x, y, 0, 0)`, the
    /// units of its own target (carried in the velocity slots,
    /// [`Normalisation::conditioned`]) and that target.
    fn point(&self, p: &Point) -> ([f64; 4], Normalisation, [f64; 2]) {
        match &self.region {
            Some(r) => {
                let target = [p[3], p[4]];
                (
                    [p[1], p[2], 0.0, 0.0],
                    Normalisation::conditioned(&self.scales, r, target),
                    target,
                )
            }
            None => (
                [p[1], p[2], p[3], p[4]],
                self.normalisation,
                self.problem.target,
            ),
        }
    }

    /// The forecast's land when it enters as a boundary condition
    /// ([`crate::model::obstacle::LandTreatment::Boundary`]).
    pub fn land_boundary(&self) -> Option<&crate::model::gridded::land::LandMap> {
        if self.problem.avoidance.land != crate::model::obstacle::LandTreatment::Boundary {
            return None;
        }
        crate::model::obstacle::land(&self.problem.obstacles)
    }

    /// Batch `batch` as engine inputs, in the network's units ([`Normalisation`]): interior
    /// points with their residual coefficients and terminal points with the terminal cost
    /// (over the value scale) as target; with land as a boundary, the points drawn on land
    /// join the terminal points with the value of running aground there,
    /// `V(t, p) = (T - t) L(p)` ([`crate::model::obstacle::LandTreatment::Boundary`]).
    pub fn batch<T: Real>(
        &self,
        batch: u64,
        pool: Option<&[Point]>,
    ) -> (InteriorBatch<T>, TerminalBatch<T>) {
        let (ip, tp) = self.points(batch, pool);
        let norm = &self.normalisation;
        let dynamics = &self.problem.dynamics;
        let control = 1 + dynamics.control_index();
        let gain = norm.residual_gain(dynamics.control_gain(), control);
        let mut ib = InteriorBatch {
            x: Vec::with_capacity(ip.len() * 5),
            d: Vec::with_capacity(ip.len() * 5),
            c: Vec::with_capacity(ip.len()),
            gain: T::of(gain),
            control,
        };
        for p in &ip {
            let (s, norm, target) = self.point(p);
            let (d, c) = self.problem.residual_coefficients_to(&s, p[0], target);
            let d = norm.residual_direction(&d);
            ib.x.extend(norm.input(&s, p[0]).map(T::of));
            ib.d.extend(d.iter().map(|v| T::of(*v)));
            ib.c.push(T::of(c));
        }
        let mut tb = TerminalBatch {
            x: Vec::with_capacity(tp.len() * 5),
            target: Vec::with_capacity(tp.len()),
        };
        let land = self.land_boundary();
        for p in &tp {
            let (s, norm, target) = self.point(p);
            tb.x.extend(norm.input(&s, p[0]).map(T::of));
            let k = match land {
                Some(l) if l.contains([s[0], s[1]]) => {
                    (self.problem.horizon - p[0]) * self.problem.objective_cost_to(&s, target)
                }
                _ => self.problem.terminal_cost(&s),
            };
            tb.target.push(T::of(k / norm.value));
        }
        (ib, tb)
    }
}

/// Half-widths of the uniform jitter of on-policy points in the problem's units
/// ([`Scales`]): time (`tau`), position (`L`), velocity (`V`); in the paper's problem s, m and
/// m/s.
pub const TRAJECTORY_JITTER: [f64; 3] = [0.05, 0.25, 0.1];

/// The points of on-policy sampling for refresh `refresh` of a run with seed `seed`: every
/// `(t_k, s_k)` of the closed-loop trajectories of `net` (the DGM policy, eq. (15), in the
/// run's units, on the problem's evaluation grid and among its obstacles) from
/// `config.sampling.trajectory_starts` initial states drawn as the paper's evaluation states
/// (`x - x_T, y - y_T ~ U[-8 L, 8 L]`, `vx, vy ~ U[-2 V, 2 V]`, again while inside an obstacle)
/// from a stream of their own; a trajectory that collides contributes its states up to the
/// point of contact. The same network, seed and refresh give the same pool.
pub fn trajectory_pool(
    net: &crate::net::DgmNet<f64>,
    config: &Config,
    seed: u64,
    refresh: u64,
) -> crate::Result<Vec<Point>> {
    use crate::control::protocol::Protocol;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7A0_0000_0000_0000);
    rng.set_stream(refresh + 1);
    let starts = crate::control::states::evaluation_states(
        config,
        config.sampling.trajectory_starts,
        &mut rng,
    )?;
    let policy = crate::control::policy::DgmPolicy::trained(net.clone(), "on-policy", config);
    let protocol = Protocol::of(config);
    let nodes = protocol.grid.nodes();
    Ok(protocol
        .rollout(&starts, &policy)
        .iter()
        .flat_map(|tr| {
            // A collided trajectory up to its point of contact (the rest is the vehicle at rest
            // there, not a state the policy steers through).
            let end = tr.contact_index().map_or(tr.states.len(), |c| c + 1);
            tr.states[..end]
                .iter()
                .zip(&nodes)
                .map(|(s, t)| [*t, s[0], s[1], s[2], s[3]])
        })
        .collect())
}

#[cfg(test)]
mod conditioned_tests;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, Preset};
    use crate::model::disturbance::DisturbanceName;
    use crate::model::problem::TrainingObjective;

    /// The sampler of `cfg` with its seed replaced.
    fn seeded(cfg: &Config, seed: u64) -> Sampler {
        Sampler {
            seed,
            ..Sampler::of(cfg)
        }
    }

    #[test]
    fn batches_are_reproducible_distinct_and_in_the_box() {
        let cfg = Config::preset(Preset::Paper, DisturbanceName::Swirl);
        let s = seeded(&cfg, 3);
        let (a, b) = s.points(5, None);
        assert_eq!(s.points(5, None), (a.clone(), b.clone()));
        assert_ne!(s.points(6, None).0, a);
        assert_eq!(a.len(), 10_000);
        assert!(
            a.iter()
                .all(|p| (-1.0..10.0).contains(&p[0]) && p[1].abs() <= 20.0 && p[4].abs() <= 4.0)
        );
        assert!(b.iter().all(|p| p[0] == 10.0));
        // Uniform: the mean time is near 4.5, a quarter of x below -10.
        let mt: f64 = a.iter().map(|p| p[0]).sum::<f64>() / a.len() as f64;
        assert!((mt - 4.5).abs() < 0.15, "{mt}");
        let q = a.iter().filter(|p| p[1] < -10.0).count() as f64 / a.len() as f64;
        assert!((q - 0.25).abs() < 0.02, "{q}");
        let (ib, tb) = s.batch::<f64>(5, None);
        let st = [a[0][1], a[0][2], a[0][3], a[0][4]];
        let (d, c) = s.problem.residual_coefficients(&st, a[0][0]);
        assert_eq!(&ib.d[..5], &d);
        assert_eq!(ib.c[0], c);
        assert!(tb.target.iter().all(|v| *v == 0.0));
    }

    #[test]
    fn near_target_share_lands_in_the_disc() {
        let mut cfg = Config::preset(Preset::Quick, DisturbanceName::Swirl);
        cfg.sampling.interior_points = 2_000;
        cfg.sampling.near_target_fraction = 0.25;
        cfg.sampling.near_target_radius = 3.0;
        let s = seeded(&cfg, 1);
        let (a, _) = s.points(0, None);
        let inside = a.iter().filter(|p| p[1].hypot(p[2]) <= 3.0).count() as f64 / a.len() as f64;
        // 25% by construction plus the box's own share of the disc (pi 9 / 1600 = 1.8%).
        assert!((inside - (0.25 + 0.75 * 0.0177)).abs() < 0.03, "{inside}");
        assert!(a[..500].iter().all(|p| p[1].hypot(p[2]) <= 3.0));
        // Velocities of those points span the box unless a speed limit is set.
        assert!(a[..500].iter().any(|p| p[3].hypot(p[4]) > 2.0));
        let mut slow = s.clone();
        slow.config.near_target_speed = Some(0.5);
        let (b, _) = slow.points(0, None);
        assert!(b[..500].iter().all(|p| p[3].hypot(p[4]) <= 0.5));
        assert!(b[500..].iter().any(|p| p[3].hypot(p[4]) > 2.0));
        // Uniform in the disc: a quarter of them within half the radius.
        let half = b[..500].iter().filter(|p| p[3].hypot(p[4]) <= 0.25).count() as f64 / 500.0;
        assert!((half - 0.25).abs() < 0.06, "{half}");
    }

    /// The reach value: no running cost (`c = 0`), the residual keeps `W_t`, every terminal
    /// point at the horizon with its distance to the disc's edge `d - r` (worked out here from
    /// the point, in the network's units), no point left out of the interior for the disc.
    #[test]
    fn reach_value_has_no_running_cost_and_the_distance_at_the_horizon() {
        let mut cfg = Config::preset(Preset::Quick, DisturbanceName::Swirl);
        cfg.problem.objective = TrainingObjective::Reach;
        cfg.problem.target = [1.0, -2.0];
        cfg.sampling.interior_points = 800;
        cfg.sampling.terminal_points = 300;
        let s = seeded(&cfg, 2);
        let (a, b) = s.points(0, None);
        assert_eq!((a.len(), b.len()), (800, 300));
        assert!(b.iter().all(|p| p[0] == s.problem.horizon));
        let (ib, tb) = s.batch::<f64>(0, None);
        assert!(ib.c.iter().all(|c| *c == 0.0));
        let value = s.normalisation.value;
        assert!(
            ib.d.chunks(5)
                .all(|d| d[0] == value / s.normalisation.scale[0])
        );
        for (p, k) in b.iter().zip(&tb.target) {
            let expected = ((p[1] - 1.0).hypot(p[2] + 2.0) - 0.5) / value;
            assert!(
                (k - expected).abs() < 1e-12,
                "{p:?}: {k} against {expected}"
            );
        }
        assert!(tb.target.iter().any(|k| *k > 5.0 / value));
    }

    /// On-policy points: the share after the near-target ones lies within the jitter of a pool
    /// point; without a pool they come from the box; the pool is the closed-loop trajectories
    /// (reproducible, every step of every trajectory, starting in the evaluation box at t0).
    #[test]
    fn on_policy_share_lies_on_the_trajectories() {
        let mut cfg = Config::preset(Preset::Quick, DisturbanceName::Swirl);
        cfg.network.width = 6;
        cfg.network.layers = 1;
        // The quick preset's 1,000 interior points, 10% of them near the target.
        cfg.sampling.trajectory_fraction = 0.2;
        cfg.sampling.trajectory_starts = 5;
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let net = crate::net::DgmNet::<f64>::glorot(cfg.architecture(), &mut rng);
        let pool = trajectory_pool(&net, &cfg, 3, 0).unwrap();
        assert_eq!(pool.len(), 5 * 1001);
        assert_eq!(pool, trajectory_pool(&net, &cfg, 3, 0).unwrap());
        assert_ne!(pool, trajectory_pool(&net, &cfg, 3, 1).unwrap());
        for tr in pool.chunks(1001) {
            assert_eq!(tr[0][0], 1e-10);
            assert!(tr[0][1..3].iter().all(|v| v.abs() <= 8.0));
            assert!(tr[0][3..5].iter().all(|v| v.abs() <= 2.0));
            assert!((tr[1000][0] - 10.0).abs() < 1e-12);
            // Consecutive states one Euler step of the DGM control apart.
            use crate::control::policy::Policy;
            let policy = crate::control::policy::DgmPolicy::new(net.clone(), "p");
            for k in [0, 500] {
                let st = [tr[k][1], tr[k][2], tr[k][3], tr[k][4]];
                let mut u = [0.0];
                policy.controls(&[st], tr[k][0], &mut u);
                let next = cfg.dynamics().euler_step(&st, tr[k][0], u[0], 0.01);
                assert_eq!(
                    next,
                    [tr[k + 1][1], tr[k + 1][2], tr[k + 1][3], tr[k + 1][4]]
                );
            }
        }
        let s = seeded(&cfg, 2);
        let (a, _) = s.points(0, Some(&pool));
        let j = TRAJECTORY_JITTER;
        // Within the jitter of a trajectory point, in state only or in time and state.
        let close = |p: &Point, q: &Point, time: bool| {
            (!time || (p[0] - q[0]).abs() <= j[0])
                && (1..3).all(|k| (p[k] - q[k]).abs() <= j[1])
                && (3..5).all(|k| (p[k] - q[k]).abs() <= j[2])
        };
        let near = |p: &Point| pool.iter().any(|q| close(p, q, true));
        assert!(a[100..300].iter().all(near));
        assert!(a[300..].iter().filter(|p| near(p)).count() < 50);
        let (b, _) = s.points(0, None);
        assert!(b[100..300].iter().filter(|p| near(p)).count() < 20);
        // A curriculum's window [6, 10]: every interior point in it, the on-policy ones still
        // at states of the trajectories (those before the window moved in time only).
        let mut late = s.clone();
        late.config.time[0] = 6.0;
        let (w, _) = late.points(0, Some(&pool));
        assert!(w.iter().all(|p| (6.0 - j[0]..=10.0 + j[0]).contains(&p[0])));
        let state_near = |p: &Point| pool.iter().any(|q| close(p, q, false));
        assert!(w[100..300].iter().all(state_near));
        assert!(w[100..300].iter().any(|p| !near(p)), "some moved in time");
    }

    /// With obstacles, the first `obstacle_fraction` of the box's points lie within the band of
    /// an obstacle's boundary, and the running cost carries the penalty; the points before them
    /// are those drawn without obstacles.
    #[test]
    fn obstacle_share_lies_in_the_band() {
        use crate::model::obstacle::Obstacle;
        let mut cfg = Config::preset(Preset::Quick, DisturbanceName::Constant);
        cfg.sampling.interior_points = 1_000;
        let plain = Sampler::of(&cfg);
        cfg.problem.obstacles = vec![
            Obstacle::Circle {
                centre: [-4.0, -3.5],
                radius: 1.5,
            },
            Obstacle::Polygon {
                vertices: vec![[2.5, 1.5], [3.0, 1.5], [3.0, 6.5], [2.5, 6.5]],
            },
        ];
        let s = Sampler::of(&cfg);
        let (a, _) = s.points(3, None);
        let (b, _) = plain.points(3, None);
        // 100 near the target, then 0.2 x 900 = 180 near the obstacles.
        let band = cfg.sampling.obstacle_band;
        let near = |p: &Point| {
            s.problem
                .obstacles
                .iter()
                .any(|o| o.signed_distance([p[1], p[2]]).abs() <= band)
        };
        assert!(a[100..280].iter().all(near));
        assert!(a[280..].iter().filter(|p| near(p)).count() < 200);
        assert_eq!(a[..100], b[..100]);
        // Both obstacles get points.
        assert!(a[100..280].iter().any(|p| p[1] < 0.0) && a[100..280].iter().any(|p| p[1] > 2.0));
        // The penalty is in the interior points' running cost.
        let (ia, _) = s.batch::<f64>(3, None);
        let (ib, _) = plain.batch::<f64>(3, None);
        assert!((100..280).all(|i| ia.c[i] > ib.c[i]));
    }
}
