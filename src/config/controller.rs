//! `[controller]`: how a trained value becomes the control a vehicle runs, beside eq. (15):
//! terminal guidance near the target and the obstacle guard.

use crate::Result;
use serde::{Deserialize, Serialize};

/// The controller's settings. Each is off at 0; absent, off for the paper's problem and set by
/// the forecast rule in a forecast ([`super::FORECAST_CAPTURE_RADII`],
/// [`super::FORECAST_GUARD_LOOKAHEAD`]; `auv-dgm config MISSION` shows which applied).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Terminal guidance (m): within this distance of the target the controller heads
    /// straight for it (the baseline's control) instead of following the value's gradient. It
    /// bridges the last stretch where the network cannot resolve the value (a target beside a
    /// coast); see [`crate::control::policy::DgmPolicy`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub capture_radius: Option<f64>,
    /// The obstacle guard's look-ahead `H` (s): a control whose path, the heading held for
    /// `H`, would touch an obstacle or land becomes the clear heading whose path ends nearest
    /// the target through the water ([`crate::control::guard::ObstacleGuard`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub guard_lookahead: Option<f64>,
    /// The obstacle guard's allowance for a wrong forecast `e` (m/s): its held paths drift at
    /// `e` towards the nearest obstacle or land besides the forecast's current, so a heading
    /// that grazes the coast in the forecast is blocked ([`crate::control::guard::ObstacleGuard`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub guard_drift: Option<f64>,
    /// How the value becomes a dynamic vehicle's thrust ([`ControlLaw`]); absent, eq. (15)
    /// on the dynamic vehicle's own value, except in a forecast (the forecast rule,
    /// [`super::Config::adapt_to_forecast`]: [`ControlLaw::Tracking`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub law: Option<ControlLaw>,
}

/// How a dynamic vehicle is steered (`[controller] law`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlLaw {
    /// Eq. (15) on the value of the vehicle's own problem, `V(t, x, y, vx, vy)`.
    Value,
    /// The value is that of the kinematic vehicle of the same still-water speed `S = a / kf`,
    /// `V(t, x, y)` (trained so), and the thrust tracks the velocity it asks for
    /// ([`crate::control::tracking::Tracking`]): over hours the dynamic vehicle's velocity
    /// follows its heading within a few time constants, and the kinematic value's routes are
    /// learnt far better than the dynamic value's (docs/currents.md).
    Tracking,
}

impl ControllerConfig {
    /// The capture radius when terminal guidance is on (`> 0`).
    pub fn capture(&self) -> Option<f64> {
        self.capture_radius.filter(|&r| r > 0.0)
    }

    /// The look-ahead when the obstacle guard is on (`> 0`).
    pub fn lookahead(&self) -> Option<f64> {
        self.guard_lookahead.filter(|&h| h > 0.0)
    }

    /// The guard's drift allowance (m/s; 0 when unset).
    pub fn drift(&self) -> f64 {
        self.guard_drift.unwrap_or(0.0)
    }

    /// Whether the obstacle guard is on.
    pub fn guards(&self) -> bool {
        self.lookahead().is_some()
    }

    /// Whether nothing is set (the section is then left out of a saved configuration).
    pub fn is_unset(&self) -> bool {
        *self == ControllerConfig::default()
    }

    /// Whether the value is the kinematic vehicle's and the thrust tracks it
    /// ([`ControlLaw::Tracking`]).
    pub fn tracks(&self) -> bool {
        self.law == Some(ControlLaw::Tracking)
    }

    /// Checks each setting: finite and `>= 0`.
    pub fn validate(&self) -> Result<()> {
        self.validate_as([
            "controller.capture_radius",
            "controller.guard_lookahead",
            "controller.guard_drift",
        ])
    }

    /// [`ControllerConfig::validate`], the settings named `names` (the command line's
    /// `--capture-radius`, `--guard-lookahead` and `--guard-drift`, say).
    pub fn validate_as(&self, names: [&str; 3]) -> Result<()> {
        let notes = [
            " m (0: no terminal guidance)",
            " s (0: no obstacle guard)",
            " m/s (0: the forecast taken as it is)",
        ];
        let values = [self.capture_radius, self.guard_lookahead, self.guard_drift];
        for ((v, name), note) in values.into_iter().zip(names).zip(notes) {
            if let Some(v) = v {
                crate::error::ensure_non_negative(name, v, note)?;
            }
        }
        Ok(())
    }
}
