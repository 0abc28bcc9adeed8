//! Maps over the plane: the value (the paper's Figure 3), the control field (Figure 4), the
//! trajectories over the disturbance (Figure 5) and the current of a forecast at several
//! instants. Each is given the values it draws (see [`crate::report::fields`] for the
//! network's).

use super::render::*;
use super::scene::Scene;
use crate::Result;
use crate::control::simulate::Trajectory;
use crate::model::disturbance::Disturbance;
use crate::model::vehicle::State;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// A network's value `V(t, x, y, 0, 0)` at the cell centres of a [`ValueGrid::CELLS`]-square
/// grid over a scene, at several times: what [`value_figure`] draws.
#[derive(Debug, Clone)]
pub struct ValueGrid {
    /// The times of the panels (s).
    pub times: Vec<f64>,
    /// Per time, the values at [`ValueGrid::points`], in their order.
    pub values: Vec<Vec<f64>>,
}

impl ValueGrid {
    /// Cells per side.
    pub const CELLS: usize = 60;

    /// The states `(x, y, 0, 0)` at the cell centres, row by row from the lowest `y`.
    pub fn points(scene: &Scene) -> Vec<State> {
        lattice(scene, Self::CELLS, 0.5, 0).collect()
    }
}

/// A controller's heading `theta(t, x, y, 0, 0)` on a [`ControlField::SIDE`]-square grid of
/// points over a scene (those outside every obstacle), at several times: what
/// [`control_figure`] draws.
#[derive(Debug, Clone)]
pub struct ControlField {
    /// The points ([`ControlField::points`]).
    pub points: Vec<State>,
    /// The times (s).
    pub times: Vec<f64>,
    /// Per time, the heading (rad) at each point.
    pub angles: Vec<Vec<f64>>,
}

impl ControlField {
    /// Points per side.
    pub const SIDE: usize = 20;

    /// The grid's nodes inside the scene (a margin of one spacing), outside its obstacles.
    pub fn points(scene: &Scene) -> Vec<State> {
        lattice(scene, Self::SIDE, 1.0, 1)
            .filter(|p| {
                crate::model::obstacle::containing(&scene.obstacles, [p[0], p[1]]).is_none()
            })
            .collect()
    }
}

/// The states `(x, y, 0, 0)` of an `n`-by-`n` lattice over the scene, row by row from the
/// lowest `y`: `x_i = x_0 + (i + lead) h_x` with `h_x = (x_1 - x_0) / (n + extra)` (cell
/// centres: `lead = 0.5, extra = 0`; interior nodes: `lead = 1, extra = 1`), likewise in `y`.
fn lattice(scene: &Scene, n: usize, lead: f64, extra: usize) -> impl Iterator<Item = State> + '_ {
    let hx = (scene.x[1] - scene.x[0]) / (n + extra) as f64;
    let hy = (scene.y[1] - scene.y[0]) / (n + extra) as f64;
    (0..n * n).map(move |k| {
        [
            scene.x[0] + ((k % n) as f64 + lead) * hx,
            scene.y[0] + ((k / n) as f64 + lead) * hy,
            0.0,
            0.0,
        ]
    })
}

/// Figure 3: `V(t, x, y, 0, 0)` over the scene's region for each time, with a shared colour
/// bar, the obstacles and the target drawn on top.
pub fn value_figure(
    grid: &ValueGrid,
    scene: &Scene,
    title: &str,
    stem: &Path,
) -> Result<[PathBuf; 2]> {
    let n = ValueGrid::CELLS;
    let hx = (scene.x[1] - scene.x[0]) / n as f64;
    let hy = (scene.y[1] - scene.y[0]) / n as f64;
    let (times, grids) = (&grid.times[..], &grid.values);
    let lo = grids
        .iter()
        .flatten()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let hi = grids
        .iter()
        .flatten()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max)
        .max(lo + 1e-9);
    let cols = times.len();
    render!(stem, (330 * cols as u32 + 110, 400), |root| {
        let root = root.titled(title, font(20)).map_err(e2s)?;
        let (main, bar) = root.split_horizontally(330 * cols as u32);
        for (k, area) in main.split_evenly((1, cols)).iter().enumerate() {
            let mut chart = scene.time_panel(area, times[k])?;
            let g = &grids[k];
            chart
                .draw_series((0..n * n).map(|idx| {
                    let (i, j) = (idx % n, idx / n);
                    let (x0, y0) = (scene.x[0] + i as f64 * hx, scene.y[0] + j as f64 * hy);
                    let c = ViridisRGB::get_color(((g[idx] - lo) / (hi - lo)) as f32);
                    Rectangle::new([scene.at(x0, y0), scene.at(x0 + hx, y0 + hy)], c.filled())
                }))
                .map_err(e2s)?;
            scene.draw(&mut chart, false)?;
        }
        colorbar(&bar, lo, hi, "V(t, x, y, 0, 0) (s of cost)")
    })
}

/// The current of a time-varying field at several instants, one panel each (arrows on a
/// 17 x 17 grid, one length scale for all panels, the largest speed in the title), with the
/// obstacles (land), the target, and each trajectory set drawn up to that instant with a dot
/// where it is then (state `j` at time `j dt`): where the current carries the vehicles as
/// they go.
pub fn current_figure(
    disturbance: &Disturbance,
    times: &[f64],
    dt: f64,
    sets: &[TrajectorySet<'_>],
    scene: &Scene,
    title: &str,
    stem: &Path,
) -> Result<[PathBuf; 2]> {
    let fields: Vec<ArrowGrid> = times
        .iter()
        .map(|&t| ArrowGrid::of(disturbance, scene, t))
        .collect();
    let pmax = fields
        .iter()
        .map(ArrowGrid::largest)
        .fold(0.0, f64::max)
        .max(1e-300);
    let cols = times.len();
    render!(stem, (360 * cols as u32, 430), |root| {
        let root = root
            .titled(&format!("{title} (longest arrow {pmax:.2} m/s)"), font(20))
            .map_err(e2s)?;
        for (k, area) in root.split_evenly((1, cols)).iter().enumerate() {
            let mut chart = scene.time_panel(area, times[k])?;
            chart.draw_series(fields[k].arrows(pmax)).map_err(e2s)?;
            scene.draw(&mut chart, false)?;
            for set in sets {
                let color = set.color;
                for t in set.trajectories {
                    // State j lies at time j dt.
                    let upto = ((times[k] / dt).floor() as usize + 1).clamp(1, t.states.len());
                    let end = t.contact_index().map_or(upto, |c| (c + 1).min(upto));
                    chart
                        .draw_series(LineSeries::new(
                            t.states[..end].iter().map(|s| scene.at(s[0], s[1])),
                            color.stroke_width(1),
                        ))
                        .map_err(e2s)?;
                    let p = t.states[end - 1];
                    chart
                        .draw_series(std::iter::once(Circle::new(
                            scene.at(p[0], p[1]),
                            3,
                            color.filled(),
                        )))
                        .map_err(e2s)?;
                }
            }
        }
        Ok(())
    })
}

/// A field sampled for arrows: a 17 x 17 grid over the scene at one time, each node with its
/// position in the axes' unit and the field's value there.
struct ArrowGrid {
    nodes: Vec<(f64, f64, [f64; 2])>,
    /// The node spacing in the axes' unit.
    spacing: f64,
}

impl ArrowGrid {
    pub(super) fn of(disturbance: &Disturbance, scene: &Scene, time: f64) -> Self {
        let n = 17;
        let hm = (scene.x[1] - scene.x[0]) / (n - 1) as f64;
        let nodes = (0..n * n)
            .map(|k| {
                let (x, y) = (
                    scene.x[0] + (k % n) as f64 * hm,
                    scene.y[0] + (k / n) as f64 * hm,
                );
                let (ux, uy) = scene.at(x, y);
                (ux, uy, disturbance.at(x, y, time))
            })
            .collect();
        ArrowGrid {
            nodes,
            spacing: hm / scene.unit().0,
        }
    }

    /// The largest magnitude on the grid.
    pub(super) fn largest(&self) -> f64 {
        self.nodes
            .iter()
            .map(|g| g.2[0].hypot(g.2[1]))
            .fold(0.0, f64::max)
    }

    /// Grey arrows, the magnitude `pmax` drawn 0.85 of the spacing long.
    pub(super) fn arrows(&self, pmax: f64) -> impl Iterator<Item = PathElement<(f64, f64)>> + '_ {
        self.nodes.iter().map(move |(x, y, p)| {
            let m = p[0].hypot(p[1]);
            PathElement::new(
                arrow((*x, *y), p[1].atan2(p[0]), 0.85 * self.spacing * m / pmax),
                RGBColor(160, 160, 160).stroke_width(1),
            )
        })
    }
}

/// Figure 4: the DGM control direction `theta(t, x, y, 0, 0)` on a 20 x 20 grid over the
/// scene, one arrow colour per time (dark: `t -> 0`, light: `t -> T`), with the baseline's
/// direction (towards the target) in grey; points inside obstacles are left out. The gradients
/// come from the batched f32 path ([`DgmPolicy::controls_fast`]; a reach value's time to go for
/// each point, whatever the time: its arrows are the same at every time).
pub fn control_figure(
    field: &ControlField,
    scene: &Scene,
    title: &str,
    stem: &Path,
) -> Result<[PathBuf; 2]> {
    let h = (scene.x[1] - scene.x[0]) / (ControlField::SIDE + 1) as f64;
    let (pts, times, fields) = (&field.points, &field.times[..], &field.angles);
    let u = scene.unit().0;
    let h = h / u;
    let tgt = scene.target;
    let tmax = times.iter().cloned().fold(0.0, f64::max).max(1e-9);
    let (tscale, tunit) = time_unit(tmax);
    render!(stem, (760, 660), |root| {
        let (main, bar) = root.split_horizontally(650);
        let mut chart = scene.map(&main, title)?;
        scene.draw(&mut chart, true)?;
        chart
            .draw_series(pts.iter().map(|p| {
                PathElement::new(
                    arrow(
                        scene.at(p[0], p[1]),
                        (tgt[1] - p[1]).atan2(tgt[0] - p[0]),
                        0.8 * h,
                    ),
                    RGBColor(190, 190, 190).stroke_width(3),
                )
            }))
            .map_err(e2s)?
            .label("baseline")
            .legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 20, y)],
                    RGBColor(190, 190, 190).stroke_width(3),
                )
            });
        for (k, f) in fields.iter().enumerate() {
            let c = ViridisRGB::get_color((times[k] / tmax) as f32);
            chart
                .draw_series(pts.iter().zip(f).map(|(p, th)| {
                    PathElement::new(arrow(scene.at(p[0], p[1]), *th, 0.8 * h), c.stroke_width(1))
                }))
                .map_err(e2s)?;
        }
        legend(&mut chart, 13, 0.8)?;
        colorbar(
            &bar,
            0.0,
            tmax / tscale,
            &format!("t ({tunit}) of the DGM arrows"),
        )
    })
}

/// A set of trajectories to draw in one colour.
pub struct TrajectorySet<'a> {
    /// Legend label.
    pub label: String,
    /// Line colour.
    pub color: RGBColor,
    /// The trajectories.
    pub trajectories: &'a [Trajectory],
    /// Steps at which the controller changed (a triangle on each trajectory still under way
    /// there; none: empty).
    pub switches: Vec<usize>,
}

impl<'a> TrajectorySet<'a> {
    /// The sets of a study's trajectory figure: the first `k` trajectories of the DGM policy
    /// (red), of the baseline (blue) and, when given, of the surrogate optimum (green).
    pub fn comparison(
        policy: &'a [Trajectory],
        baseline: &'a [Trajectory],
        optimal: &'a [Trajectory],
        k: usize,
    ) -> Vec<Self> {
        let mut sets = vec![
            TrajectorySet {
                label: "DGM".into(),
                color: RGBColor(210, 30, 30),
                trajectories: &policy[..k],
                switches: Vec::new(),
            },
            TrajectorySet {
                label: "baseline".into(),
                color: RGBColor(30, 60, 210),
                trajectories: &baseline[..k],
                switches: Vec::new(),
            },
        ];
        if !optimal.is_empty() {
            sets.push(TrajectorySet {
                label: "optimal (surrogate)".into(),
                color: RGBColor(20, 150, 60),
                trajectories: &optimal[..k],
                switches: Vec::new(),
            });
        }
        sets
    }
}

/// Figure 5: trajectories over the disturbance's vector field, with the target disc and the
/// obstacles; a cross marks where a trajectory collided.
pub fn trajectory_figure(
    disturbance: &Disturbance,
    sets: &[TrajectorySet<'_>],
    scene: &Scene,
    title: &str,
    stem: &Path,
) -> Result<[PathBuf; 2]> {
    render!(stem, (700, 700), |root| {
        let mut chart = scene.map(root, title)?;
        let grid = ArrowGrid::of(disturbance, scene, 0.0);
        let pmax = grid.largest();
        if pmax > 0.0 {
            chart
                .draw_series(grid.arrows(pmax))
                .map_err(e2s)?
                .label(if disturbance.is_water_velocity() {
                    format!("current at t = 0 (max {pmax:.2} m/s)")
                } else {
                    format!("disturbance (max {pmax:.2} m/s^2)")
                })
                .legend(|(x, y)| {
                    PathElement::new(
                        vec![(x, y), (x + 20, y)],
                        RGBColor(160, 160, 160).stroke_width(1),
                    )
                });
        }
        scene.draw(&mut chart, true)?;
        for set in sets {
            let color = set.color;
            for (i, t) in set.trajectories.iter().enumerate() {
                let end = t.contact_index().map_or(t.states.len(), |c| c + 1);
                let s = chart
                    .draw_series(LineSeries::new(
                        t.states[..end].iter().map(|s| scene.at(s[0], s[1])),
                        color.stroke_width(2),
                    ))
                    .map_err(e2s)?;
                if i == 0 {
                    s.label(set.label.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
                }
                if let Some(c) = t.contact_index() {
                    let p = t.states[c];
                    chart
                        .draw_series(std::iter::once(Cross::new(
                            scene.at(p[0], p[1]),
                            6,
                            color.stroke_width(3),
                        )))
                        .map_err(e2s)?;
                }
                chart
                    .draw_series(std::iter::once(Circle::new(
                        scene.at(t.states[0][0], t.states[0][1]),
                        3,
                        color.filled(),
                    )))
                    .map_err(e2s)?;
                let marks = set.switches.iter().filter(|&&k| k < end).map(|&k| {
                    TriangleMarker::new(scene.at(t.states[k][0], t.states[k][1]), 6, BLACK.filled())
                });
                let m = chart.draw_series(marks).map_err(e2s)?;
                if i == 0 && !set.switches.is_empty() {
                    m.label("controller switch")
                        .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, BLACK.filled()));
                }
            }
        }
        let (rx, ry) = scene.ranges();
        let drawn = sets.iter().flat_map(|set| {
            set.trajectories
                .iter()
                .flat_map(|t| t.states.iter().map(|s| scene.at(s[0], s[1])))
        });
        let taken = scene.geo.as_ref().map(|_| super::graticule::BAR_CORNER);
        let corner = emptiest_corner(
            drawn,
            [rx.start, rx.end],
            [ry.start, ry.end],
            (0.4, 0.22),
            taken,
        );
        legend_at(&mut chart, 13, 0.85, corner)?;
        Ok(())
    })
}
