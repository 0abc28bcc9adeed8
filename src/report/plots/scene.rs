//! What a map of the plane shows: the region, the target disc, the obstacles and land, and
//! the axes in m or km.

use super::render::*;
use crate::control::protocol::Protocol;
use crate::model::obstacle::Obstacle;
use crate::model::vehicle::State;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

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
    /// The forecast's map: a longitude/latitude graticule and a scale bar are drawn.
    pub geo: Option<crate::model::gridded::GeoMapping>,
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
            geo: None,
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
            geo: protocol.map().cloned(),
        }
    }

    /// The unit of the axes: `(metres per unit, name)`.
    pub(super) fn unit(&self) -> (f64, &'static str) {
        if self.x[1] - self.x[0] > 4000.0 {
            (1000.0, "km")
        } else {
            (1.0, "m")
        }
    }

    /// The drawn ranges in the axes' unit.
    pub(super) fn ranges(&self) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
        let u = self.unit().0;
        (self.x[0] / u..self.x[1] / u, self.y[0] / u..self.y[1] / u)
    }

    /// A point in the axes' unit.
    pub(super) fn at(&self, x: f64, y: f64) -> (f64, f64) {
        let u = self.unit().0;
        (x / u, y / u)
    }

    /// Draws the graticule and scale bar of a map on the Earth, the obstacles (filled grey, dark
    /// outline) and the target disc (outline) with its centre.
    pub(super) fn draw<DB: DrawingBackend>(
        &self,
        chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        legend: bool,
    ) -> Drawn {
        let graticule = self
            .geo
            .as_ref()
            .and_then(|m| super::graticule::Graticule::of(self, m));
        if let Some(g) = &graticule {
            g.draw_lines(chart)?;
        }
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
        if let Some(g) = &graticule {
            g.draw_labels(chart)?;
        }
        Ok(())
    }

    /// A figure's single map: the scene's axes under `title`.
    pub(super) fn map<'a, DB: DrawingBackend + 'a>(
        &self,
        area: &'a DrawingArea<DB, plotters::coord::Shift>,
        title: &str,
    ) -> std::result::Result<
        ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        String,
    > {
        self.chart(area, title, font(20), [10, 40, 50], 14)
    }

    /// One panel of a figure of several times: the scene's axes, captioned with `time`.
    pub(super) fn time_panel<'a, DB: DrawingBackend + 'a>(
        &self,
        area: &'a DrawingArea<DB, plotters::coord::Shift>,
        time: f64,
    ) -> std::result::Result<
        ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        String,
    > {
        self.chart(area, &time_caption(time), font(16), [8, 35, 45], 13)
    }

    /// A chart over the scene's ranges with its axes: `sizes` are the margin and the `x` and
    /// `y` label areas (px), `desc_size` the axis descriptions' font size.
    fn chart<'a, DB: DrawingBackend + 'a>(
        &self,
        area: &'a DrawingArea<DB, plotters::coord::Shift>,
        caption: &str,
        caption_font: TextStyle<'static>,
        sizes: [u32; 3],
        desc_size: u32,
    ) -> std::result::Result<
        ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        String,
    > {
        let (rx, ry) = self.ranges();
        let mut chart = ChartBuilder::on(area)
            .caption(caption, caption_font)
            .margin(sizes[0])
            .x_label_area_size(sizes[1])
            .y_label_area_size(sizes[2])
            .build_cartesian_2d(rx, ry)
            .map_err(e2s)?;
        self.axes(&mut chart, desc_size)?;
        Ok(chart)
    }

    /// Axes of a chart over positions: `x (m)`, `y (m)` (or km), no grid.
    pub(super) fn axes<DB: DrawingBackend>(
        &self,
        chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
        desc_size: u32,
    ) -> Drawn {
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
