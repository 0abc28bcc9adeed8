//! The defaults a mission in a time-varying forecast gets and the paper's problem does not.

use super::Config;
use super::{ControlLaw, OutputForm};
use crate::model::obstacle::LandTreatment;

/// The default capture radius of a mission in a forecast, in target radii
/// ([`Config::adapt_to_forecast`]): the network's value puts its minimum 600-700 m from a
/// 500 m target beside a coast (docs/lab/currents.md), so the guidance takes over beyond that.
pub const FORECAST_CAPTURE_RADII: f64 = 3.0;
/// The default look-ahead (s) of the obstacle guard of a mission in a forecast
/// ([`Config::adapt_to_forecast`], [`crate::control::guard::ObstacleGuard`]): three time
/// constants of the paper's vehicle in the NorKyst mission (`1 / friction = 100 s`), 600 m at
/// 2 m/s, under one 800 m cell of the land map; chosen on one set of start states and
/// checked on another (docs/lab/currents.md).
pub const FORECAST_GUARD_LOOKAHEAD: f64 = 300.0;
/// The default drift allowance (m/s) of the obstacle guard of a mission in a forecast
/// ([`Config::adapt_to_forecast`], [`crate::control::guard::ObstacleGuard`]): the guard's held
/// paths drift this fast towards the nearest land, so a controller sailed in a current the
/// forecast got wrong keeps off the coasts it grazes in the forecast; chosen on one set of
/// starts in perturbed truths and checked on another (docs/seatrials.md).
pub const FORECAST_GUARD_DRIFT: f64 = 0.6;

/// Which of the settings that [`Config::adapt_to_forecast`] adapts a configuration file names
/// (those it names are left as they are).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Named {
    /// `[network.output]`.
    pub output: bool,
    /// `[problem.avoidance] land`.
    pub land: bool,
}

impl Config {
    /// The defaults that a mission in a time-varying forecast needs and the paper's problem
    /// does not (docs/lab/currents.md), each unless the file names it (`named`):
    /// the controller heads straight for the target within `3 r` of it (`capture_radius`), the
    /// stretch beside a coast where the network does not resolve the value (without it the
    /// vehicles hover 600-700 m from a 500 m target, or pass it and drift onto the coast); the
    /// controller keeps off land with the obstacle guard's look-ahead of
    /// [`FORECAST_GUARD_LOOKAHEAD`] (`guard_lookahead`: the value smooths across thin land,
    /// and its gradient alone runs a quarter of the starts aground), its held paths drifting
    /// towards land at [`FORECAST_GUARD_DRIFT`] (`guard_drift`: a margin for a wrong forecast); and a kinematic vehicle's
    /// network gives the time-to-go form `V = (T - t) N` (`[network.output]`), which brings it
    /// in from more starts, sooner, and leaves the land to the guard
    /// (`[problem.avoidance] land = "guard"`): the open-water value routes through the
    /// currents within a few percent of the time-optimal arrival, where the land in the HJB
    /// blurred into detours. A dynamic vehicle in a forecast is steered by the tracking law
    /// (`law = "tracking"`, [`super::ControlLaw::Tracking`]) unless the file names `law`: its
    /// value is then the kinematic vehicle's, with that vehicle's defaults (its own dynamic
    /// value reached the target from 34 of 60 starts of a held-out mission where the kinematic
    /// vehicle's reached from all; docs/currents.md). Other problems are left as they are.
    pub fn adapt_to_forecast(&mut self, named: Named) {
        if !self.disturbance.varies_in_time() {
            return;
        }
        let k = &mut self.controller;
        if k.capture_radius.is_none() {
            k.capture_radius = Some(FORECAST_CAPTURE_RADII * self.problem.target_radius);
        }
        if k.guard_lookahead.is_none() {
            k.guard_lookahead = Some(FORECAST_GUARD_LOOKAHEAD);
        }
        if k.guard_drift.is_none() {
            k.guard_drift = Some(FORECAST_GUARD_DRIFT);
        }
        if self.vehicle.kinematic_speed().is_none()
            && self.disturbance.is_water_velocity()
            && k.law.is_none()
        {
            k.law = Some(ControlLaw::Tracking);
        }
        if self.vehicle.kinematic_speed().is_none() && !self.controller.tracks() {
            return;
        }
        if !named.output && self.network.output.kind == OutputForm::Value {
            self.network.output.kind = OutputForm::TimeToGo;
        }
        if !named.land
            && self.problem.avoidance.land == LandTreatment::Boundary
            && self.controller.guards()
        {
            self.problem.avoidance.land = LandTreatment::Guard;
        }
    }
}
