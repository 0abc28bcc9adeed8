//! The network's values for the map figures: its value on [`ValueGrid`]'s cells and its
//! control on [`ControlField`]'s points, at the figures' times.

use crate::control::policy::DgmPolicy;
use crate::report::plots::{self, ControlField, Scene, ValueGrid};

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

/// The network's two map figures, drawn into `dir`: its value at `t = 0, H/4, H/2, 3H/4`
/// (`H` the horizon) and its control (a kinematic vehicle's heading; else the control at
/// rest, `v = 0`) at `t = 0, 0.099 H, ..., 0.99 H`. Named `value`, `control` (with a `name`:
/// `value_{name}`, `control_{name}`, and the name in the titles); returns the value figure's
/// PNG and SVG, then the control figure's.
pub fn network_maps(
    policy: &DgmPolicy,
    scene: &Scene,
    horizon: f64,
    kinematic: bool,
    name: Option<&str>,
    dir: &std::path::Path,
) -> crate::Result<[[std::path::PathBuf; 2]; 2]> {
    let named = |title: &str, stem: &str| match name {
        Some(n) => (format!("{title}, {n}"), dir.join(format!("{stem}_{n}"))),
        None => (title.to_string(), dir.join(stem)),
    };
    let times: Vec<f64> = [1e-10, 0.25 * horizon, 0.5 * horizon, 0.75 * horizon].into();
    let (title, stem) = named(
        if kinematic {
            "Value function V(t, x, y)"
        } else {
            "Value function V(t, x, y, 0, 0)"
        },
        "value",
    );
    let value = plots::value_figure(&value_grid(policy, &times, scene), scene, &title, &stem)?;
    let times: Vec<f64> = (0..=10)
        .map(|k| k as f64 * 0.099 * horizon + 1e-10)
        .collect();
    let (title, stem) = named(
        if kinematic {
            "DGM heading"
        } else {
            "DGM control at v = 0"
        },
        "control",
    );
    let control =
        plots::control_figure(&control_field(policy, &times, scene), scene, &title, &stem)?;
    Ok([value, control])
}
