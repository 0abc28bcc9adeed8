//! Obstacles: closed regions of the plane the vehicle must keep out of (land, platforms,
//! exclusion zones), as circles and simple polygons.
//!
//! Each obstacle has a signed distance `sd(p)` (m): the distance from `p` to its boundary,
//! negative inside. The HJB problem sees obstacles through a smooth penalty of `sd` in the
//! running cost ([`Avoidance`]); the simulator sees them as they are: a step whose segment
//! touches the closed region is a collision ([`Obstacle::first_contact`]).

use crate::Result;
use crate::error::ensure;
use serde::{Deserialize, Serialize};

/// A point of the plane `(x, y)` (m).
pub type Point = [f64; 2];

/// The land of a gridded forecast, shared between the problem's copies (compared by the
/// forecast's checksum).
#[derive(Debug, Clone)]
pub struct Land(pub std::sync::Arc<crate::model::gridded::land::LandMap>);

impl PartialEq for Land {
    fn eq(&self, other: &Self) -> bool {
        self.0.checksum == other.0.checksum
    }
}

impl Serialize for Land {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        self.0.serialize(s)
    }
}

/// One obstacle, a closed region (its boundary belongs to it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// The land of the gridded forecast the problem is posed in (its masked cells); not
    /// written in `[[problem.obstacles]]`: the forecast brings it.
    #[serde(skip_deserializing)]
    Land {
        /// The land map.
        map: Land,
    },
    /// The disc `|p - centre| <= radius`.
    Circle {
        /// Centre (m).
        centre: Point,
        /// Radius (m).
        radius: f64,
    },
    /// A simple polygon (no two edges cross or touch except neighbours at their shared
    /// vertex), its vertices in either orientation, the last joined to the first.
    Polygon {
        /// Vertices (m), at least three.
        vertices: Vec<Point>,
    },
}

fn sub(a: Point, b: Point) -> Point {
    [a[0] - b[0], a[1] - b[1]]
}

fn dot(a: Point, b: Point) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

fn cross(a: Point, b: Point) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// The point of the segment `[a, b]` nearest to `p`, as the parameter `s` in `[0, 1]` of
/// `a + s (b - a)`.
fn nearest_on_segment(p: Point, a: Point, b: Point) -> f64 {
    let ab = sub(b, a);
    let l2 = dot(ab, ab);
    if l2 == 0.0 {
        0.0
    } else {
        (dot(sub(p, a), ab) / l2).clamp(0.0, 1.0)
    }
}

/// Orientation of the triangle `(a, b, c)`: the sign of `(b - a) x (c - a)`.
fn orientation(a: Point, b: Point, c: Point) -> f64 {
    cross(sub(b, a), sub(c, a))
}

/// Whether `q`, collinear with `[a, b]`, lies within the segment's bounding box.
fn on_segment(a: Point, b: Point, q: Point) -> bool {
    q[0] >= a[0].min(b[0])
        && q[0] <= a[0].max(b[0])
        && q[1] >= a[1].min(b[1])
        && q[1] <= a[1].max(b[1])
}

/// Whether the closed segments `[a, b]` and `[c, d]` share a point.
fn segments_meet(a: Point, b: Point, c: Point, d: Point) -> bool {
    let (o1, o2) = (orientation(a, b, c), orientation(a, b, d));
    let (o3, o4) = (orientation(c, d, a), orientation(c, d, b));
    if ((o1 > 0.0 && o2 < 0.0) || (o1 < 0.0 && o2 > 0.0))
        && ((o3 > 0.0 && o4 < 0.0) || (o3 < 0.0 && o4 > 0.0))
    {
        return true;
    }
    (o1 == 0.0 && on_segment(a, b, c))
        || (o2 == 0.0 && on_segment(a, b, d))
        || (o3 == 0.0 && on_segment(c, d, a))
        || (o4 == 0.0 && on_segment(c, d, b))
}

/// The smallest `s` in `[0, 1]` at which `a + s (b - a)` lies on the closed segment `[c, e]`.
fn segment_entry(a: Point, b: Point, c: Point, e: Point) -> Option<f64> {
    if !segments_meet(a, b, c, e) {
        return None;
    }
    let r = sub(b, a);
    let q = sub(e, c);
    let den = cross(r, q);
    if den != 0.0 {
        // a + s r = c + u q  =>  s = (c - a) x q / (r x q).
        return Some((cross(sub(c, a), q) / den).clamp(0.0, 1.0));
    }
    // Collinear and overlapping: the first of the overlap's ends along `[a, b]`.
    let rr = dot(r, r);
    if rr == 0.0 {
        return Some(0.0);
    }
    let s_c = dot(sub(c, a), r) / rr;
    let s_e = dot(sub(e, a), r) / rr;
    let (lo, hi) = (s_c.min(s_e), s_c.max(s_e));
    Some(lo.max(0.0).min(hi.min(1.0)))
}

impl Obstacle {
    /// The edges of a polygon, `(v_i, v_{i+1})` with the last joined to the first.
    fn edges(vertices: &[Point]) -> impl Iterator<Item = (Point, Point)> + '_ {
        (0..vertices.len()).map(move |i| (vertices[i], vertices[(i + 1) % vertices.len()]))
    }

    /// Whether `p` lies in the closed region.
    pub fn contains(&self, p: Point) -> bool {
        match self {
            Obstacle::Land { map } => map.0.contains(p),
            _ => self.signed_distance(p) <= 0.0,
        }
    }

    /// `sd(p)`: the distance from `p` to the boundary, negative inside (m).
    /// Circle: `|p - c| - r`. Polygon: `+-min_i dist(p, edge_i)`, negative when the crossing
    /// number of a ray from `p` is odd.
    pub fn signed_distance(&self, p: Point) -> f64 {
        self.signed_distance_and_gradient(p).0
    }

    /// `(sd(p), grad sd(p))`. The gradient is the unit vector from the boundary's nearest point
    /// towards `p` (outside) or away from `p` (inside): circle `(p - c) / |p - c|`; polygon
    /// `+-(p - q) / |p - q|` with `q` the nearest boundary point. Where it is not defined (the
    /// circle's centre, a point on the boundary or equidistant from two edges) one of the
    /// one-sided gradients is returned.
    pub fn signed_distance_and_gradient(&self, p: Point) -> (f64, Point) {
        match self {
            Obstacle::Land { map } => map.0.signed_distance_and_gradient(p),
            Obstacle::Circle { centre, radius } => {
                let d = sub(p, *centre);
                let n = d[0].hypot(d[1]);
                let g = if n > 0.0 {
                    [d[0] / n, d[1] / n]
                } else {
                    [1.0, 0.0]
                };
                (n - radius, g)
            }
            Obstacle::Polygon { vertices } => {
                let mut best = (f64::INFINITY, [0.0, 0.0], [1.0, 0.0]);
                let mut inside = false;
                for (a, b) in Self::edges(vertices) {
                    let s = nearest_on_segment(p, a, b);
                    let q = [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])];
                    let d = sub(p, q);
                    let n = d[0].hypot(d[1]);
                    if n < best.0 {
                        // On the boundary the outward normal of the edge stands in.
                        let e = sub(b, a);
                        let len = e[0].hypot(e[1]);
                        let normal = [e[1] / len, -e[0] / len];
                        best = (n, d, normal);
                    }
                    // Crossing number of the ray to +x.
                    if (a[1] > p[1]) != (b[1] > p[1]) {
                        let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
                        if p[0] < x {
                            inside = !inside;
                        }
                    }
                }
                let (n, d, normal) = best;
                if n == 0.0 {
                    return (0.0, normal);
                }
                let g = [d[0] / n, d[1] / n];
                if inside { (-n, [-g[0], -g[1]]) } else { (n, g) }
            }
        }
    }

    /// A bound of the length of [`Obstacle::signed_distance_and_gradient`]'s gradient over the
    /// box `x in [x0, x1]`, `y in [y0, y1]`: 1 for a circle and a polygon (a unit vector),
    /// [`LandMap::gradient_bound`] for land.
    ///
    /// [`LandMap::gradient_bound`]: crate::model::gridded::land::LandMap::gradient_bound
    pub fn gradient_bound(&self, x: [f64; 2], y: [f64; 2]) -> f64 {
        match self {
            Obstacle::Land { map } => map.0.gradient_bound(x, y),
            Obstacle::Circle { .. } | Obstacle::Polygon { .. } => 1.0,
        }
    }

    /// The first point of the segment from `a` to `b` in the closed region, as the parameter `s`
    /// in `[0, 1]` of `a + s (b - a)` (`Some(0)` when `a` is inside); `None` when the segment
    /// keeps out. A segment that only touches the boundary (grazes a circle, runs along an
    /// edge) has contact.
    pub fn first_contact(&self, a: Point, b: Point) -> Option<f64> {
        if self.contains(a) {
            return Some(0.0);
        }
        match self {
            Obstacle::Land { map } => map.0.first_contact(a, b),
            Obstacle::Circle { centre, radius } => {
                // |a + s r - c|^2 = radius^2: s^2 (r.r) + 2 s (r.m) + m.m - radius^2 = 0, m = a - c.
                let (r, m) = (sub(b, a), sub(a, *centre));
                let (qa, qb, qc) = (dot(r, r), dot(r, m), dot(m, m) - radius * radius);
                if qa == 0.0 {
                    return None;
                }
                let disc = qb * qb - qa * qc;
                if disc < 0.0 {
                    return None;
                }
                let s = (-qb - disc.sqrt()) / qa;
                (0.0..=1.0).contains(&s).then_some(s)
            }
            Obstacle::Polygon { vertices } => Self::edges(vertices)
                .filter_map(|(c, e)| segment_entry(a, b, c, e))
                .min_by(f64::total_cmp),
        }
    }

    /// Whether the segment `a -> b`, with `a` outside the obstacle, touches it: as
    /// [`Obstacle::first_contact`] finds, without its check of `a` and (for land) its
    /// bisection of the point of contact.
    pub fn reached_from(&self, a: Point, b: Point) -> bool {
        match self {
            Obstacle::Land { map } => map.0.reached_from(a, b),
            _ => self.first_contact(a, b).is_some(),
        }
    }

    /// The smallest box `[[x_lo, x_hi], [y_lo, y_hi]]` holding the obstacle.
    pub fn bounding_box(&self) -> [[f64; 2]; 2] {
        match self {
            Obstacle::Land { map } => map.0.bounding_box(),
            Obstacle::Circle { centre, radius } => [
                [centre[0] - radius, centre[0] + radius],
                [centre[1] - radius, centre[1] + radius],
            ],
            Obstacle::Polygon { vertices } => {
                let mut b = [[f64::INFINITY, f64::NEG_INFINITY]; 2];
                for v in vertices {
                    for k in 0..2 {
                        b[k][0] = b[k][0].min(v[k]);
                        b[k][1] = b[k][1].max(v[k]);
                    }
                }
                b
            }
        }
    }

    /// Checks the obstacle's numbers; `what` names it in errors (`problem.obstacles[2]`).
    /// A polygon must have at least three distinct vertices, a non-zero area and no edges that
    /// cross or touch other than neighbours at their shared vertex (a simple polygon).
    pub fn validate(&self, what: &str) -> Result<()> {
        match self {
            Obstacle::Land { .. } => Ok(()),
            Obstacle::Circle { centre, radius } => {
                ensure(
                    centre.iter().all(|v| v.is_finite()),
                    &format!("{what}.centre"),
                    format!(
                        "must be two finite numbers, got {}",
                        crate::error::Nums(centre)
                    ),
                )?;
                ensure(
                    radius.is_finite() && *radius > 0.0,
                    &format!("{what}.radius"),
                    format!("must be finite and > 0, got {}", crate::error::Num(*radius)),
                )
            }
            Obstacle::Polygon { vertices } => {
                let field = format!("{what}.vertices");
                let n = vertices.len();
                ensure(
                    n >= 3,
                    &field,
                    format!("a polygon needs at least 3 vertices, got {n}"),
                )?;
                ensure(
                    n <= MAX_VERTICES,
                    &field,
                    format!("must be at most {MAX_VERTICES} vertices, got {n}"),
                )?;
                if let Some(i) = vertices
                    .iter()
                    .position(|v| !v.iter().all(|c| c.is_finite()))
                {
                    return Err(crate::Error::invalid(
                        field,
                        format!("vertex {i} is not two finite numbers: {:?}", vertices[i]),
                    ));
                }
                let area2: f64 = Self::edges(vertices).map(|(a, b)| cross(a, b)).sum();
                let scale = vertices
                    .iter()
                    .flat_map(|v| v.iter())
                    .fold(0.0f64, |m, c| m.max(c.abs()))
                    .max(1e-300);
                for i in 0..n {
                    let (a, b) = (vertices[i], vertices[(i + 1) % n]);
                    ensure(
                        a != b,
                        &field,
                        format!("vertices {i} and {} are the same point {a:?}", (i + 1) % n),
                    )?;
                    for j in i + 1..n {
                        let (c, d) = (vertices[j], vertices[(j + 1) % n]);
                        let neighbours = j == i + 1 || (i == 0 && j == n - 1);
                        let meet = if neighbours {
                            // Neighbours share one vertex; they may not fold back along each other.
                            let (shared, p, q) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                            orientation(shared, p, q) == 0.0
                                && dot(sub(p, shared), sub(q, shared)) > 0.0
                        } else {
                            segments_meet(a, b, c, d)
                        };
                        ensure(
                            !meet,
                            &field,
                            format!(
                                "edges {i} ({a:?} to {b:?}) and {j} ({c:?} to {d:?}) cross or touch: the polygon must be simple (no self-crossing); list the vertices in order around it"
                            ),
                        )?;
                    }
                }
                ensure(
                    area2.abs() > 1e-12 * scale * scale,
                    &field,
                    "the polygon has no area (its vertices are collinear)",
                )
            }
        }
    }
}

/// The most vertices of one polygon.
pub const MAX_VERTICES: usize = 10_000;

/// How the HJB problem treats obstacles, as a soft state constraint in the running cost:
/// `L_obs(p) = w sum_j sigma((m - sd_j(p)) / eps)` with the logistic `sigma(z) = 1 / (1 + e^-z)`:
/// about `w` per second within the margin `m` of an obstacle and inside it, falling smoothly to
/// 0 over a few `eps` outside the margin. The value function then rises towards the obstacles,
/// and the control `theta = atan2(-V_vy, -V_vx)` turns away from them before the vehicle's inertia
/// carries it in. The margin keeps the vehicle clear of the real boundary where the network's
/// value is only approximately right.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Avoidance {
    /// Penalty `w` (cost per second) inside the obstacles and their margin.
    pub weight: f64,
    /// Margin `m` (m) around each obstacle where the penalty is already about `w / 2`.
    pub margin: f64,
    /// Smoothing length `eps` (m) of the penalty's edge.
    pub smoothing: f64,
    /// How a forecast's land enters the HJB problem (the other obstacles by the penalty).
    #[serde(default)]
    pub land: LandTreatment,
}

/// How the HJB problem treats a forecast's land ([`Obstacle::Land`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LandTreatment {
    /// A boundary condition on the value: on land the vehicle has run aground and stays where
    /// it is, paying the running cost there for the rest of the horizon,
    /// `V(t, p) = (T - t) L(p)`, imposed at the training points that fall on land (they carry
    /// no HJB residual); the HJB residual holds in the water. Far from the target `L(p)` is
    /// its supremum, what `evaluate` charges a collided trajectory; near it the condition is
    /// milder, so that a coast beside the target does not raise the value over the target
    /// itself (with `sup L` there, the network's smoothing of the jump at the coast moved the
    /// value's minimum off the target, and no start reached it). The value rises to that of
    /// running aground across the coast at whatever sharpness the network resolves, without a
    /// penalty that closes channels narrower than its margin.
    #[default]
    Boundary,
    /// Not in the HJB at all: the value is that of open water (the residual holds on land
    /// too, in the forecast's field there), and the controller's obstacle guard
    /// ([`crate::control::guard::ObstacleGuard`], `[controller] guard_lookahead`, which must then
    /// be set) keeps the vehicle off the land, choosing a blocked control by the distance
    /// through the water. A value that does not know the land cannot blur it: wherever the
    /// guard lets it steer, it routes through the currents as the time-optimal route does
    /// (docs/lab/currents.md).
    Guard,
}

impl Default for Avoidance {
    fn default() -> Self {
        Avoidance {
            weight: 3.0,
            margin: 0.25,
            smoothing: 0.1,
            land: LandTreatment::Boundary,
        }
    }
}

impl Avoidance {
    /// Whether the penalty covers obstacle `o`: every obstacle but a forecast's land, which
    /// enters as [`LandTreatment`] says.
    pub fn penalises(&self, o: &Obstacle) -> bool {
        !matches!(o, Obstacle::Land { .. })
    }

    /// `(L_obs(p), grad L_obs(p))`, with
    /// `grad L_obs = -w / eps sum_j sigma'(z_j) grad sd_j`, `sigma' = sigma (1 - sigma)`,
    /// over the obstacles it [`Avoidance::penalises`].
    pub fn penalty_and_gradient(&self, obstacles: &[Obstacle], p: Point) -> (f64, Point) {
        let mut value = 0.0;
        let mut grad = [0.0; 2];
        for o in obstacles.iter().filter(|o| self.penalises(o)) {
            let (sd, g) = o.signed_distance_and_gradient(p);
            let z = (self.margin - sd) / self.smoothing;
            let s = 1.0 / (1.0 + (-z).exp());
            value += self.weight * s;
            let ds = -self.weight * s * (1.0 - s) / self.smoothing;
            grad[0] += ds * g[0];
            grad[1] += ds * g[1];
        }
        (value, grad)
    }

    /// `L_obs(p)` alone.
    pub fn penalty(&self, obstacles: &[Obstacle], p: Point) -> f64 {
        obstacles
            .iter()
            .filter(|o| self.penalises(o))
            .map(|o| {
                let z = (self.margin - o.signed_distance(p)) / self.smoothing;
                self.weight / (1.0 + (-z).exp())
            })
            .sum()
    }

    /// Checks the numbers (`what` is `problem.avoidance`).
    pub fn validate(&self, what: &str) -> Result<()> {
        use crate::error::{ensure_non_negative, ensure_positive};
        ensure_non_negative(&format!("{what}.weight"), self.weight, "")?;
        ensure_non_negative(&format!("{what}.margin"), self.margin, "")?;
        ensure_positive(&format!("{what}.smoothing"), self.smoothing)
    }
}

/// The first contact of the segment `[a, b]` with any obstacle: the parameter `s` in `[0, 1]`.
pub fn first_contact(obstacles: &[Obstacle], a: Point, b: Point) -> Option<f64> {
    obstacles
        .iter()
        .filter_map(|o| o.first_contact(a, b))
        .min_by(f64::total_cmp)
}

/// The forecast's land among `obstacles`, if any.
pub fn land(obstacles: &[Obstacle]) -> Option<&crate::model::gridded::land::LandMap> {
    obstacles.iter().find_map(|o| match o {
        Obstacle::Land { map } => Some(&*map.0),
        _ => None,
    })
}

/// The index of the first obstacle holding `p`.
pub fn containing(obstacles: &[Obstacle], p: Point) -> Option<usize> {
    obstacles.iter().position(|o| o.contains(p))
}

#[cfg(test)]
mod tests;
