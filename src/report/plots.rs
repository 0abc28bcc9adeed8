//! Figures (PNG and SVG): training losses (paper Figure 2), value function (Figure 3), control
//! field (Figure 4), trajectories over the disturbance field (Figure 5) and a histogram of
//! per-state cost differences. The font (DejaVu Sans, in `assets/`) is compiled in and, in the
//! SVG files, embedded as a data URL, so the figures render the same on a fresh machine.

use crate::control::evaluate::Protocol;
use crate::control::policy::DgmPolicy;
use crate::control::simulate::Trajectory;
use crate::fsutil::write_atomic;
use crate::model::disturbance::Disturbance;
use crate::model::obstacle::Obstacle;
use crate::model::vehicle::State;
use crate::{Error, Result};
use base64::Engine;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use std::path::{Path, PathBuf};
use std::sync::Once;

/// Font family name used by every figure.
pub const FONT: &str = "DejaVu Sans";
static FONT_BYTES: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES)
            .unwrap_or_else(|_| panic!("the compiled-in font is valid"));
    });
}

type DrawResult = std::result::Result<(), String>;

fn e2s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// The legend of a chart: labels of `size` pt on a white box of opacity `opacity`, framed.
fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    size: u32,
    opacity: f64,
) -> std::result::Result<(), String> {
    legend_at(chart, size, opacity, SeriesLabelPosition::UpperRight)
}

/// As [`legend`], in the corner `position`.
fn legend_at<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    size: u32,
    opacity: f64,
    position: SeriesLabelPosition,
) -> std::result::Result<(), String> {
    chart
        .configure_series_labels()
        .position(position)
        .label_font(font(size))
        .background_style(WHITE.mix(opacity))
        .border_style(BLACK)
        .draw()
        .map_err(e2s)
}

/// The corner of the region `x` x `y` whose box of `share` of the width and height holds the
/// fewest of `points`: where a legend hides the least data.
fn emptiest_corner(
    points: impl Iterator<Item = (f64, f64)> + Clone,
    x: [f64; 2],
    y: [f64; 2],
    share: (f64, f64),
) -> SeriesLabelPosition {
    let (w, h) = ((x[1] - x[0]) * share.0, (y[1] - y[0]) * share.1);
    let corners = [
        (
            SeriesLabelPosition::UpperRight,
            [x[1] - w, x[1]],
            [y[1] - h, y[1]],
        ),
        (
            SeriesLabelPosition::UpperLeft,
            [x[0], x[0] + w],
            [y[1] - h, y[1]],
        ),
        (
            SeriesLabelPosition::LowerRight,
            [x[1] - w, x[1]],
            [y[0], y[0] + h],
        ),
        (
            SeriesLabelPosition::LowerLeft,
            [x[0], x[0] + w],
            [y[0], y[0] + h],
        ),
    ];
    corners
        .into_iter()
        .map(|(pos, bx, by)| {
            let n = points
                .clone()
                .filter(|p| p.0 >= bx[0] && p.0 <= bx[1] && p.1 >= by[0] && p.1 <= by[1])
                .count();
            (n, pos)
        })
        .min_by_key(|c| c.0)
        .map(|c| c.1)
        .unwrap_or(SeriesLabelPosition::UpperRight)
}

/// Expands a drawing body once per backend (PNG and SVG) and renders both.
macro_rules! render {
    ($stem:expr, $size:expr, |$root:ident| $body:block) => {
        render_both(
            $stem,
            $size,
            |$root: &DrawingArea<BitMapBackend<'_>, Shift>| -> DrawResult { $body },
            |$root: &DrawingArea<SVGBackend<'_>, Shift>| -> DrawResult { $body },
        )
    };
}

/// Renders `png_draw` to `stem.png` and `svg_draw` to `stem.svg` (atomically); returns both
/// paths. Use through the `render!` macro, which gives both the same body.
fn render_both<F, G>(
    stem: &Path,
    size: (u32, u32),
    png_draw: F,
    svg_draw: G,
) -> Result<[PathBuf; 2]>
where
    F: Fn(&DrawingArea<BitMapBackend<'_>, Shift>) -> DrawResult,
    G: Fn(&DrawingArea<SVGBackend<'_>, Shift>) -> DrawResult,
{
    register_font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    if let Some(dir) = png.parent() {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let fail = |p: &Path, m: String| Error::invalid("figure", format!("{}: {m}", p.display()));
    let tmp = png.with_extension("png.tmp.png");
    {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(&png, e.to_string()))?;
        png_draw(&root).map_err(|m| fail(&png, m))?;
        root.present().map_err(|e| fail(&png, e.to_string()))?;
    }
    std::fs::rename(&tmp, &png).map_err(|e| Error::io(&png, e))?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| fail(&svg, e.to_string()))?;
        svg_draw(&root).map_err(|m| fail(&svg, m))?;
        root.present().map_err(|e| fail(&svg, e.to_string()))?;
    }
    write_atomic(&svg, embed_font(&text).as_bytes())?;
    Ok([png, svg])
}

/// Inserts an `@font-face` rule with the font as a base64 data URL after the `<svg ...>` tag.
fn embed_font(svg: &str) -> String {
    let b64 = base64::engine::general_purpose::STANDARD.encode(FONT_BYTES);
    let style = format!(
        "<defs><style>@font-face {{ font-family: '{FONT}'; src: url(data:font/ttf;base64,{b64}) format('truetype'); }}</style></defs>"
    );
    match svg
        .find("<svg")
        .and_then(|i| svg[i..].find('>').map(|j| i + j + 1))
    {
        Some(at) => format!("{}{}{}", &svg[..at], style, &svg[at..]),
        None => svg.to_string(),
    }
}

/// One run's loss history: `(step, interior, terminal, total)`.
#[derive(Debug, Clone)]
pub struct LossCurve {
    /// Panel title.
    pub label: String,
    /// Rows of `losses.csv`.
    pub rows: Vec<[f64; 4]>,
}

/// Reads `losses.csv` (`step,interior,terminal,total`).
pub fn read_losses(path: &Path, label: &str) -> Result<LossCurve> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .filter_map(|s| s.trim().parse().ok())
            .collect();
        if v.len() != 4 {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                line: i + 1,
                message: "expected 4 numbers step,interior,terminal,total".into(),
            });
        }
        rows.push([v[0], v[1], v[2], v[3]]);
    }
    Ok(LossCurve {
        label: label.to_string(),
        rows,
    })
}

fn font(size: u32) -> TextStyle<'static> {
    TextStyle::from((FONT, size).into_font()).color(&BLACK)
}

/// What a map of the plane shows: the square region drawn, the target disc and the
/// obstacles. Coordinates are drawn in m, or in km when the region is wider than 4 km.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The drawn range of `x` (m).
    pub x: [f64; 2],
    /// The drawn range of `y` (m).
    pub y: [f64; 2],
    /// The target point (m).
    pub target: [f64; 2],
    /// Its radius (m).
    pub radius: f64,
    /// Obstacles to draw (filled grey).
    pub obstacles: Vec<Obstacle>,
}

impl Scene {
    /// The paper's maps: `[-extent, extent]^2` around the origin, no obstacles.
    pub fn paper(extent: f64) -> Self {
        Scene {
            x: [-extent, extent],
            y: [-extent, extent],
            target: [0.0, 0.0],
            radius: 0.5,
            obstacles: Vec::new(),
        }
    }

    /// A square around the target, the initial states and the obstacles, with a tenth more on
    /// each side.
    pub fn of(protocol: &Protocol, states: &[State]) -> Self {
        let mut lo = protocol.target;
        let mut hi = protocol.target;
        let mut grow = |p: [f64; 2]| {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        };
        for s in states {
            grow([s[0], s[1]]);
        }
        // A forecast's land spans its grid: the scene frames the states, the target and the
        // other obstacles, and the land is drawn where it falls.
        for o in protocol
            .obstacles
            .iter()
            .filter(|o| !matches!(o, Obstacle::Land { .. }))
        {
            let [bx, by] = o.bounding_box();
            grow([bx[0], by[0]]);
            grow([bx[1], by[1]]);
        }
        let half = 0.5
            * (hi[0] - lo[0])
                .max(hi[1] - lo[1])
                .max(4.0 * protocol.radius)
            * 1.1;
        let c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        Scene {
            x: [c[0] - half, c[0] + half],
            y: [c[1] - half, c[1] + half],
            target: protocol.target,
            radius: protocol.radius,
            obstacles: protocol.obstacles.clone(),
        }
    }

    /// The unit of the axes: `(metres per unit, name)`.
    fn unit(&self) -> (f64, &'static str) {
        if self.x[1] - self.x[0] > 4000.0 {
            (1000.0, "km")
        } else {
            (1.0, "m")
        }
    }

    /// The drawn ranges in the axes' unit.
    fn ranges(&self) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
        let u = self.unit().0;
        (self.x[0] / u..self.x[1] / u, self.y[0] / u..self.y[1] / u)
    }

    /// A point in the axes' unit.
    fn at(&self, x: f64, y: f64) -> (f64, f64) {
        let u = self.unit().0;
        (x / u, y / u)
    }

    /// Draws the obstacles (filled grey, dark outline) and the target disc (outline) with its
    /// centre.
    fn draw<DB: DrawingBackend>(
        &self,
        chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        legend: bool,
    ) -> DrawResult {
        let fill = RGBColor(150, 150, 150);
        for (i, o) in self.obstacles.iter().enumerate() {
            let outline: Vec<(f64, f64)> = match o {
                Obstacle::Land { map } => {
                    // One filled rectangle per land cell (half a cell on each side of its node).
                    let m = &map.0;
                    let half = |a: &[f64], k: usize| {
                        let lo = if k > 0 {
                            0.5 * (a[k] - a[k - 1])
                        } else {
                            0.5 * (a[1.min(a.len() - 1)] - a[0])
                        };
                        let hi = if k + 1 < a.len() {
                            0.5 * (a[k + 1] - a[k])
                        } else {
                            lo
                        };
                        (a[k] - lo, a[k] + hi)
                    };
                    let nx = m.x.len();
                    let land_fill = RGBColor(205, 190, 150);
                    let s = chart
                        .draw_series((0..m.land.len()).filter(|&c| m.land[c]).map(|c| {
                            let (x0, x1) = half(&m.x, c % nx);
                            let (y0, y1) = half(&m.y, c / nx);
                            Rectangle::new([self.at(x0, y0), self.at(x1, y1)], land_fill.filled())
                        }))
                        .map_err(e2s)?;
                    if legend {
                        s.label("land").legend(move |(x, y)| {
                            Rectangle::new([(x, y - 5), (x + 20, y + 5)], land_fill.filled())
                        });
                    }
                    continue;
                }
                Obstacle::Circle { centre, radius } => (0..=96)
                    .map(|k| {
                        let a = std::f64::consts::TAU * k as f64 / 96.0;
                        self.at(centre[0] + radius * a.cos(), centre[1] + radius * a.sin())
                    })
                    .collect(),
                Obstacle::Polygon { vertices } => vertices
                    .iter()
                    .chain(vertices.first())
                    .map(|v| self.at(v[0], v[1]))
                    .collect(),
            };
            let s = chart
                .draw_series(std::iter::once(Polygon::new(
                    outline.clone(),
                    fill.filled(),
                )))
                .map_err(e2s)?;
            if legend && i == 0 {
                s.label("obstacle").legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 20, y + 5)], fill.filled())
                });
            }
            chart
                .draw_series(std::iter::once(PathElement::new(
                    outline,
                    RGBColor(60, 60, 60).stroke_width(1),
                )))
                .map_err(e2s)?;
        }
        let disc: Vec<(f64, f64)> = (0..=64)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / 64.0;
                self.at(
                    self.target[0] + self.radius * a.cos(),
                    self.target[1] + self.radius * a.sin(),
                )
            })
            .collect();
        chart
            .draw_series(std::iter::once(PathElement::new(
                disc,
                BLACK.stroke_width(2),
            )))
            .map_err(e2s)?;
        chart
            .draw_series(std::iter::once(Circle::new(
                self.at(self.target[0], self.target[1]),
                4,
                BLACK.filled(),
            )))
            .map_err(e2s)?;
        Ok(())
    }

    /// One panel of a figure of several times: the scene's axes, captioned with `time`.
    fn time_panel<'a, DB: DrawingBackend + 'a>(
        &self,
        area: &'a DrawingArea<DB, plotters::coord::Shift>,
        time: f64,
    ) -> std::result::Result<
        ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        String,
    > {
        let (rx, ry) = self.ranges();
        let mut chart = ChartBuilder::on(area)
            .caption(time_caption(time), font(16))
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(rx, ry)
            .map_err(e2s)?;
        self.axes(&mut chart, 13)?;
        Ok(chart)
    }

    /// Axes of a chart over positions: `x (m)`, `y (m)` (or km), no grid.
    fn axes<DB: DrawingBackend>(
        &self,
        chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        desc_size: u32,
    ) -> DrawResult {
        let u = self.unit().1;
        // Long coordinates (a forecast grid's km from its projection's origin) without decimals,
        // so that the tick labels keep clear of the axis description.
        let tick = |v: &f64| {
            if v.abs() >= 100.0 {
                format!("{v:.0}")
            } else {
                format!("{v:.1}")
            }
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(6)
            .y_labels(6)
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .x_desc(format!("x ({u})"))
            .y_desc(format!("y ({u})"))
            .label_style(font(12))
            .axis_desc_style(font(desc_size))
            .draw()
            .map_err(e2s)
    }
}

/// Figure 2: training losses (log scale) of several runs, one panel each.
pub fn losses_figure(curves: &[LossCurve], stem: &Path) -> Result<[PathBuf; 2]> {
    let n = curves.len().max(1) as u32;
    render!(stem, (520 * n, 420), |root| {
        let panels = root.split_evenly((1, curves.len().max(1)));
        for (area, c) in panels.iter().zip(curves) {
            let max_step = c.rows.last().map_or(1.0, |r| r[0]).max(1.0);
            let positive = |v: f64| if v > 0.0 { v } else { f64::NAN };
            let vals: Vec<f64> = c
                .rows
                .iter()
                .flat_map(|r| [r[1], r[2], r[3]])
                .filter(|v| *v > 0.0)
                .collect();
            let lo = vals
                .iter()
                .cloned()
                .fold(f64::INFINITY, f64::min)
                .max(1e-12);
            let hi = vals.iter().cloned().fold(0.0, f64::max).max(lo * 10.0);
            let mut chart = ChartBuilder::on(area)
                .caption(&c.label, font(20))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(70)
                .build_cartesian_2d(0.0..max_step, (lo * 0.8..hi * 1.2).log_scale())
                .map_err(e2s)?;
            chart
                .configure_mesh()
                .x_desc("Adam step")
                .y_desc("loss")
                .x_label_formatter(&|v| format!("{v:.0}"))
                .label_style(font(13))
                .axis_desc_style(font(15))
                .y_label_formatter(&|v| format!("{v:.0e}"))
                .draw()
                .map_err(e2s)?;
            // Thin the curve to at most ~2000 points per series.
            let stride = (c.rows.len() / 2000).max(1);
            for (k, name, color) in [
                (3, "total", BLACK),
                (1, "interior", RED),
                (2, "terminal", BLUE),
            ] {
                chart
                    .draw_series(LineSeries::new(
                        c.rows
                            .iter()
                            .step_by(stride)
                            .map(|r| (r[0], positive(r[k])))
                            .filter(|p| p.1.is_finite()),
                        color.stroke_width(2),
                    ))
                    .map_err(e2s)?
                    .label(name)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
            }
            legend(&mut chart, 14, 0.8)?;
        }
        Ok(())
    })
}

fn colorbar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lo: f64,
    hi: f64,
    desc: &str,
) -> DrawResult {
    let mut chart = ChartBuilder::on(area)
        .margin_top(30)
        .margin_bottom(45)
        .margin_right(8)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(e2s)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_x_axis()
        .y_desc(desc)
        .label_style(font(12))
        .axis_desc_style(font(13))
        .draw()
        .map_err(e2s)?;
    let k = 100;
    chart
        .draw_series((0..k).map(|i| {
            let a = lo + (hi - lo) * i as f64 / k as f64;
            let b = lo + (hi - lo) * (i + 1) as f64 / k as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                ViridisRGB::get_color(i as f32 / k as f32).filled(),
            )
        }))
        .map_err(e2s)?;
    Ok(())
}

/// Figure 3: `V(t, x, y, 0, 0)` over the scene's region for each time, with a shared colour
/// bar, the obstacles and the target drawn on top.
pub fn value_figure(
    policy: &DgmPolicy,
    times: &[f64],
    scene: &Scene,
    title: &str,
    stem: &Path,
) -> Result<[PathBuf; 2]> {
    let n = 60usize;
    let hx = (scene.x[1] - scene.x[0]) / n as f64;
    let hy = (scene.y[1] - scene.y[0]) / n as f64;
    let grids: Vec<Vec<f64>> = times
        .iter()
        .map(|&t| {
            let mut pts = Vec::with_capacity(n * n);
            for j in 0..n {
                for i in 0..n {
                    pts.push([
                        scene.x[0] + (i as f64 + 0.5) * hx,
                        scene.y[0] + (j as f64 + 0.5) * hy,
                        0.0,
                        0.0,
                    ]);
                }
            }
            policy.values(&pts, t)
        })
        .collect();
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
    fn of(disturbance: &Disturbance, scene: &Scene, time: f64) -> Self {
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
    fn largest(&self) -> f64 {
        self.nodes
            .iter()
            .map(|g| g.2[0].hypot(g.2[1]))
            .fold(0.0, f64::max)
    }

    /// Grey arrows, the magnitude `pmax` drawn 0.85 of the spacing long.
    fn arrows(&self, pmax: f64) -> impl Iterator<Item = PathElement<(f64, f64)>> + '_ {
        self.nodes.iter().map(move |(x, y, p)| {
            let m = p[0].hypot(p[1]);
            PathElement::new(
                arrow((*x, *y), p[1].atan2(p[0]), 0.85 * self.spacing * m / pmax),
                RGBColor(160, 160, 160).stroke_width(1),
            )
        })
    }
}

/// `t = 2.5 s`, or in minutes or hours for long horizons.
fn time_caption(t: f64) -> String {
    if t >= 7200.0 {
        format!("t = {:.1} h", t / 3600.0)
    } else if t >= 120.0 {
        format!("t = {:.1} min", t / 60.0)
    } else {
        format!("t = {t:.1} s")
    }
}

fn arrow(from: (f64, f64), angle: f64, len: f64) -> Vec<(f64, f64)> {
    let to = (from.0 + len * angle.cos(), from.1 + len * angle.sin());
    let head = 0.35 * len;
    let l = (
        to.0 - head * (angle - 0.5).cos(),
        to.1 - head * (angle - 0.5).sin(),
    );
    let r = (
        to.0 - head * (angle + 0.5).cos(),
        to.1 - head * (angle + 0.5).sin(),
    );
    vec![from, to, l, to, r]
}

/// Figure 4: the DGM control direction `theta(t, x, y, 0, 0)` on a 20 x 20 grid over the
/// scene, one arrow colour per time (dark: `t -> 0`, light: `t -> T`), with the baseline's
/// direction (towards the target) in grey; points inside obstacles are left out. The gradients
/// come from the batched f32 path ([`DgmPolicy::controls_fast`]; a reach value's time to go for
/// each point, whatever the time: its arrows are the same at every time).
pub fn control_figure(
    policy: &DgmPolicy,
    times: &[f64],
    scene: &Scene,
    title: &str,
    stem: &Path,
) -> Result<[PathBuf; 2]> {
    let n = 20usize;
    let h = (scene.x[1] - scene.x[0]) / (n + 1) as f64;
    let hy = (scene.y[1] - scene.y[0]) / (n + 1) as f64;
    let pts: Vec<[f64; 4]> = (0..n * n)
        .map(|k| {
            [
                scene.x[0] + ((k % n) + 1) as f64 * h,
                scene.y[0] + ((k / n) + 1) as f64 * hy,
                0.0,
                0.0,
            ]
        })
        .filter(|p| crate::model::obstacle::containing(&scene.obstacles, [p[0], p[1]]).is_none())
        .collect();
    let u = scene.unit().0;
    let h = h / u;
    let tgt = scene.target;
    let fields: Vec<Vec<f64>> = times
        .iter()
        .map(|&t| policy.controls_fast(&pts, t))
        .collect();
    let tmax = times.iter().cloned().fold(0.0, f64::max).max(1e-9);
    let (tscale, tunit) = if tmax >= 7200.0 {
        (3600.0, "h")
    } else if tmax >= 120.0 {
        (60.0, "min")
    } else {
        (1.0, "s")
    };
    render!(stem, (760, 660), |root| {
        let (main, bar) = root.split_horizontally(650);
        let (rx, ry) = scene.ranges();
        let mut chart = ChartBuilder::on(&main)
            .caption(title, font(20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(rx, ry)
            .map_err(e2s)?;
        scene.axes(&mut chart, 14)?;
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
            },
            TrajectorySet {
                label: "baseline".into(),
                color: RGBColor(30, 60, 210),
                trajectories: &baseline[..k],
            },
        ];
        if !optimal.is_empty() {
            sets.push(TrajectorySet {
                label: "optimal (surrogate)".into(),
                color: RGBColor(20, 150, 60),
                trajectories: &optimal[..k],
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
        let (rx, ry) = scene.ranges();
        let mut chart = ChartBuilder::on(root)
            .caption(title, font(20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(rx, ry)
            .map_err(e2s)?;
        scene.axes(&mut chart, 14)?;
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
            }
        }
        let (rx, ry) = scene.ranges();
        let drawn = sets.iter().flat_map(|set| {
            set.trajectories
                .iter()
                .flat_map(|t| t.states.iter().map(|s| scene.at(s[0], s[1])))
        });
        let corner = emptiest_corner(drawn, [rx.start, rx.end], [ry.start, ry.end], (0.4, 0.22));
        legend_at(&mut chart, 13, 0.85, corner)?;
        Ok(())
    })
}

/// Histograms of per-state differences `J_dgm - J_baseline`, one panel per named list.
pub fn histogram_figure(panels: &[(String, Vec<f64>)], stem: &Path) -> Result<[PathBuf; 2]> {
    let cols = panels.len().max(1);
    render!(stem, (420 * cols as u32, 380), |root| {
        for (area, (title, d)) in root.split_evenly((1, cols)).iter().zip(panels) {
            let lo0 = d.iter().cloned().fold(f64::INFINITY, f64::min).min(-0.1);
            let hi = d.iter().cloned().fold(f64::NEG_INFINITY, f64::max).max(0.1);
            // Bins of width w with 0 on an edge; a bin holds (a, a + w], so ties (0) fall in
            // the last bin of "DGM no worse" (red), as the improvement proportion counts them.
            let w = (hi - lo0) / 24.0;
            let lo = -(-lo0 / w).ceil() * w;
            let bins = ((hi - lo) / w).ceil().max(1.0) as usize;
            let mut counts = vec![0u32; bins];
            for v in d {
                let k = ((v - lo) / w).ceil() as isize - 1;
                counts[k.clamp(0, bins as isize - 1) as usize] += 1;
            }
            let cmax = counts.iter().cloned().max().unwrap_or(1).max(1);
            let mut chart = ChartBuilder::on(area)
                .caption(title, font(16))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(40)
                .build_cartesian_2d(lo..hi, 0u32..cmax + 1)
                .map_err(e2s)?;
            chart
                .configure_mesh()
                .x_desc("J_dgm - J_baseline (negative: DGM better)")
                .y_desc("states")
                .label_style(font(12))
                .axis_desc_style(font(13))
                .draw()
                .map_err(e2s)?;
            chart
                .draw_series(counts.iter().enumerate().map(|(i, c)| {
                    let x0 = lo + i as f64 * w;
                    let color = if x0 + w <= 1e-9 * w {
                        RGBColor(200, 40, 40)
                    } else {
                        RGBColor(40, 80, 200)
                    };
                    Rectangle::new([(x0, 0), (x0 + w, *c)], color.filled())
                }))
                .map_err(e2s)?;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(0.0, 0), (0.0, cmax + 1)],
                    BLACK.stroke_width(1),
                )))
                .map_err(e2s)?;
        }
        Ok(())
    })
}
