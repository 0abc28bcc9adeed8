//! A mission conditioned on the target (`[problem] target_region`, [`TargetRegion`]): its
//! checks, and the target chosen at use ([`Config::with_target`]).

use super::Config;
use crate::error::{Num, Nums, ensure};
use crate::model::gridded::Position;
use crate::model::obstacle::containing;
pub use crate::model::target_region::TargetRegion;
use crate::{Error, Result};

impl Config {
    /// The checks of a conditioned configuration ([`ProblemConfig::target_region`]): a
    /// kinematic vehicle (the target takes its velocity slots), the surrogate value, no
    /// on-policy points, the box inside the sampling box, and some of it a target.
    ///
    /// [`ProblemConfig::target_region`]: super::ProblemConfig::target_region
    pub(super) fn validate_target_region(&self, region: &TargetRegion) -> Result<()> {
        region.validate()?;
        let what = "problem.target_region";
        if self.vehicle.kinematic_speed().is_none() {
            return Err(Error::invalid(
                what,
                "needs a kinematic vehicle (vehicle.kind = \"kinematic\"): the network takes the target in the slots of the state that a kinematic vehicle leaves at 0",
            ));
        }
        if self.problem.objective != crate::model::problem::TrainingObjective::Surrogate {
            return Err(Error::invalid(
                what,
                "needs problem.objective = \"surrogate\" (the default)",
            ));
        }
        if self.sampling.trajectory_fraction > 0.0 {
            return Err(Error::invalid(
                "sampling.trajectory_fraction",
                "must be 0 with problem.target_region (on-policy trajectories steer for one target)",
            ));
        }
        let [[x0, x1], [y0, y1]] = self.sampling.position_box();
        if !(x0 <= region.x[0] && region.x[1] <= x1 && y0 <= region.y[0] && region.y[1] <= y1) {
            return Err(Error::invalid(
                what,
                format!(
                    "x in {}, y in {} reaches beyond the sampling box x in [{x0}, {x1}], y in [{y0}, {y1}] (sampling.position_x, position_y): the network would never see those targets",
                    Nums(&region.x),
                    Nums(&region.y)
                ),
            ));
        }
        let obstacles = self.obstacles();
        let n = 64;
        let some = (0..n * n).any(|k| {
            let p = [
                region.x[0] + (region.x[1] - region.x[0]) * ((k % n) as f64 + 0.5) / n as f64,
                region.y[0] + (region.y[1] - region.y[0]) * ((k / n) as f64 + 0.5) / n as f64,
            ];
            region.serves(p, &obstacles)
        });
        ensure(
            some,
            what,
            format!(
                "has no point at least land_clearance = {} m from land and obstacles: lower the clearance or move the box",
                Num(region.land_clearance)
            ),
        )
    }

    /// The point `p` in the problem's plane (m): as given, or from longitude/latitude
    /// through this configuration's forecast map ([`Position::in_plane`], refusals naming
    /// `name`).
    pub fn position_in_plane(&self, p: Position, name: &str) -> Result<[f64; 2]> {
        p.in_plane(self.disturbance.gridded().map(|g| g.geo()), name)
    }

    /// This configuration steering for `target` (`--target X,Y`, Python's `target=`): for a
    /// conditioned network, the target it is asked for, checked to be one it serves (in the
    /// region, off land and obstacles, at least the region's clearance from them); a network
    /// of one target refuses a target, and a conditioned one refuses to run without one.
    /// The target may be given in longitude/latitude for a model trained in a forecast with a
    /// map projection ([`Position::in_plane`]).
    pub fn with_target(&self, target: Option<Position>) -> Result<Config> {
        let target = target
            .map(|p| self.position_in_plane(p, "--target"))
            .transpose()?;
        let region = self.problem.target_region;
        let (region, t) = match (region, target) {
            (None, None) => return Ok(self.clone()),
            (None, Some(t)) => {
                return Err(Error::invalid(
                    "--target",
                    format!(
                        "{t:?}: this model was trained for the one target {:?} (it has no problem.target_region); leave --target out",
                        self.problem.target
                    ),
                ));
            }
            (Some(r), None) => {
                return Err(Error::invalid(
                    "--target",
                    format!(
                        "this model takes the target as an input ({}): pass --target X,Y (Python: target=(x, y)), in metres",
                        region_text(&r)
                    ),
                ));
            }
            (Some(r), Some(t)) => (r, t),
        };
        ensure(
            t.iter().all(|v| v.is_finite()),
            "--target",
            format!("must be two finite numbers X,Y, got {}", Nums(&t)),
        )?;
        if !region.holds(t) {
            return Err(Error::invalid(
                "--target",
                format!(
                    "{t:?} lies outside {}: the network was trained for targets inside it",
                    region_text(&region)
                ),
            ));
        }
        let obstacles = self.obstacles();
        if let Some(i) = containing(&obstacles, t) {
            return Err(Error::invalid(
                "--target",
                format!("{t:?} lies on {}", self.obstacle_name(i)),
            ));
        }
        if !region.serves(t, &obstacles) {
            return Err(Error::invalid(
                "--target",
                format!(
                    "{t:?} lies within problem.target_region.land_clearance = {} m of land or an obstacle: the network was trained for targets farther out",
                    Num(region.land_clearance)
                ),
            ));
        }
        let mut c = self.clone();
        c.problem.target = t;
        c.validate_target()?;
        Ok(c)
    }
}

/// `problem.target_region x in [lo, hi], y in [lo, hi]`, for messages.
fn region_text(region: &TargetRegion) -> String {
    format!(
        "problem.target_region x in {}, y in {}",
        Nums(&region.x),
        Nums(&region.y)
    )
}

/// A kinematic mission (1 m/s in the paper's constant field, horizon 10 s) with a circle of
/// radius 1 at (3, 1.5) and the targets of the box x in [-4, 6], y in [-2, 2] at least 0.5 m
/// from it: laid from TOML, as a user writes it (the tests' fixture).
#[cfg(test)]
pub(crate) fn conditioned_fixture() -> Config {
    let text = "[vehicle]\nkind = \"kinematic\"\nspeed = 1.0\n\
        [problem]\ntarget_region = { x = [-4.0, 6.0], y = [-2.0, 2.0], land_clearance = 0.5 }\n\
        [[problem.obstacles]]\nkind = \"circle\"\ncentre = [3.0, 1.5]\nradius = 1.0\n";
    Config::overlay_str(
        &Config::preset(
            super::Preset::Quick,
            crate::model::disturbance::DisturbanceName::Constant,
        ),
        text,
        std::path::Path::new("region.toml"),
    )
    .unwrap()
    .into_inner()
}

#[cfg(test)]
mod tests;
