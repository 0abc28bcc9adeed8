//! Figures (PNG and SVG): training losses (paper Figure 2), value function (Figure 3), control
//! field (Figure 4), trajectories over the disturbance field (Figure 5), the current of a
//! forecast and a histogram of per-state cost differences. The font (DejaVu Sans, in
//! `assets/`) is compiled in and, in the SVG files, embedded as a data URL, so the figures
//! render the same on a fresh machine. Figures are given values; they run no network.

#[macro_use]
mod render;
mod charts;
mod graticule;
mod maps;
mod scene;

pub use charts::{SpeedSeries, histogram_figure, losses_figure, velocity_lag_figure};
pub use maps::{
    ControlField, TrajectorySet, ValueGrid, control_figure, current_figure, trajectory_figure,
    value_figure,
};
pub use render::FONT;
pub use scene::Scene;
