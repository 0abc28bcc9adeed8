//! A box of targets (`[problem] target_region = { x = [..], y = [..] }`): a network
//! conditioned on the target takes it as input, `V(t, x, y; x_T, y_T)` (the target as a
//! "virtual state" with zero dynamics, as DeepReach treats a parameter), in the slots that a
//! kinematic vehicle's state leaves at 0 ([`crate::net::Normalisation::conditioned`]);
//! training draws a target for every point ([`TargetRegion::draw`]).

use crate::Result;
use crate::error::{Nums, ensure};
use crate::model::obstacle::{Obstacle, containing};
use serde::{Deserialize, Serialize};

/// The box of targets a conditioned network serves (m, in the problem's plane).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetRegion {
    /// Range of the target's `x` (m).
    pub x: [f64; 2],
    /// Range of the target's `y` (m).
    pub y: [f64; 2],
    /// The least distance (m) of a target from land and obstacles (their signed distance):
    /// training draws none nearer, and a nearer one is refused at use (default 0: any point
    /// of the water).
    #[serde(default)]
    pub land_clearance: f64,
}

impl TargetRegion {
    /// The box's centre `c` (m).
    pub fn centre(&self) -> [f64; 2] {
        [0.5 * (self.x[0] + self.x[1]), 0.5 * (self.y[0] + self.y[1])]
    }

    /// The box's half-widths `h` (m): the target's input is `(x_T - c) / h`, in `[-1, 1]`.
    pub fn half_widths(&self) -> [f64; 2] {
        [0.5 * (self.x[1] - self.x[0]), 0.5 * (self.y[1] - self.y[0])]
    }

    /// Whether `p` lies in the box.
    pub fn holds(&self, p: [f64; 2]) -> bool {
        (self.x[0]..=self.x[1]).contains(&p[0]) && (self.y[0]..=self.y[1]).contains(&p[1])
    }

    /// Whether `p` is a target the network serves: in the box, at least `land_clearance`
    /// from every obstacle and off all of them.
    pub fn serves(&self, p: [f64; 2], obstacles: &[Obstacle]) -> bool {
        self.holds(p)
            && containing(obstacles, p).is_none()
            && obstacles
                .iter()
                .all(|o| o.signed_distance(p) >= self.land_clearance)
    }

    /// A target drawn uniformly over the targets the network serves ([`TargetRegion::serves`]):
    /// a point of the box drawn until it is one, at most 10,000 tries (the last kept;
    /// validation found some).
    pub fn draw(&self, obstacles: &[Obstacle], rng: &mut impl rand::Rng) -> [f64; 2] {
        let mut p = self.centre();
        for _ in 0..10_000 {
            p = [
                rng.gen_range(self.x[0]..self.x[1]),
                rng.gen_range(self.y[0]..self.y[1]),
            ];
            if self.serves(p, obstacles) {
                break;
            }
        }
        p
    }

    /// Checks the box: finite, each range increasing, the clearance finite and `>= 0`.
    pub fn validate(&self) -> Result<()> {
        let what = "problem.target_region";
        for (axis, r) in [("x", self.x), ("y", self.y)] {
            ensure(
                r.iter().all(|v| v.is_finite()) && r[0] < r[1],
                &format!("{what}.{axis}"),
                format!(
                    "must be two finite numbers [low, high] with low < high, got {}",
                    Nums(&r)
                ),
            )?;
        }
        crate::error::ensure_non_negative(
            &format!("{what}.land_clearance"),
            self.land_clearance,
            "",
        )
    }
}
