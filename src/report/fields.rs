//! The network's values for the map figures: its value on [`ValueGrid`]'s cells and its
//! control on [`ControlField`]'s points, at the figures' times.

use crate::control::policy::DgmPolicy;
use crate::report::plots::{ControlField, Scene, ValueGrid};

/// `V(t, x, y, 0, 0)` of `policy` on the value figure's grid over `scene` at each of `times`.
pub fn value_grid(policy: &DgmPolicy, times: &[f64], scene: &Scene) -> ValueGrid {
    let points = ValueGrid::points(scene);
    ValueGrid {
        times: times.to_vec(),
        values: times.iter().map(|&t| policy.values(&points, t)).collect(),
    }
}

/// The controls of `policy` on the control figure's points over `scene` at each of `times`,
/// from the batched f32 path ([`DgmPolicy::controls_fast`]; a reach value's time to go for
/// each point, whatever the time: its arrows are the same at every time).
pub fn control_field(policy: &DgmPolicy, times: &[f64], scene: &Scene) -> ControlField {
    let points = ControlField::points(scene);
    let angles = times
        .iter()
        .map(|&t| policy.controls_fast(&points, t))
        .collect();
    ControlField {
        points,
        times: times.to_vec(),
        angles,
    }
}
