//! Over a map of a forecast's plane: a longitude/latitude graticule (round degrees, labelled
//! at the map's lower and left edges) and a scale bar, through the forecast's map
//! ([`GeoMapping`]).

use super::render::*;
use super::scene::Scene;
use crate::model::gridded::GeoMapping;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

/// The graticule's step (degrees) for a span of `span` degrees: the smallest of 0.01, 0.02,
/// 0.05, 0.1, ... that gives at most five lines.
pub(super) fn step(span: f64) -> f64 {
    let mut s = 0.01;
    for k in 0.. {
        s = [1.0, 2.0, 5.0][k % 3] * 10f64.powi(k as i32 / 3 - 2);
        if span / s <= 5.0 {
            break;
        }
    }
    s
}

/// The scale bar's length (m): the largest 1, 2 or 5 times a power of ten within a quarter of
/// the map's width `width` (m).
pub(super) fn bar_length(width: f64) -> f64 {
    let quarter = width / 4.0;
    let p = 10f64.powf(quarter.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * p)
        .find(|l| *l <= quarter)
        .unwrap_or(p)
}

/// A degree value with the hemisphere: `4.65°E`, `60.8°N`.
pub(super) fn degrees(v: f64, step: f64, positive: char, negative: char) -> String {
    let decimals = if step < 0.1 {
        2
    } else if step < 1.0 {
        1
    } else {
        0
    };
    let h = if v < 0.0 { negative } else { positive };
    format!("{:.*}°{h}", decimals, v.abs())
}

/// One line of a graticule in the axes' units, its label and where the label goes.
type Line = (Vec<(f64, f64)>, String, (f64, f64));

/// A graticule laid over a scene: its lines and the scale bar.
pub(super) struct Graticule {
    lines: Vec<Line>,
    bar: ([(f64, f64); 4], String, (f64, f64)),
}

/// The corner the scale bar takes (legends go elsewhere).
pub(super) const BAR_CORNER: SeriesLabelPosition = SeriesLabelPosition::UpperLeft;

impl Graticule {
    /// The meridians and parallels at round degrees across `scene` (each labelled where it
    /// leaves the map: a meridian at its lowest point, a parallel at its leftmost) and a scale
    /// bar in the upper left; `None` where the map cannot invert the region.
    pub(super) fn of(scene: &Scene, map: &GeoMapping) -> Option<Graticule> {
        let ([x0, x1], [y0, y1]) = (scene.x, scene.y);
        // The region's extent in degrees, from a lattice of its points.
        let mut lon = [f64::INFINITY, f64::NEG_INFINITY];
        let mut lat = lon;
        for i in 0..=20 {
            for j in 0..=20 {
                let (x, y) = (
                    x0 + (x1 - x0) * i as f64 / 20.0,
                    y0 + (y1 - y0) * j as f64 / 20.0,
                );
                let [a, b] = map.to_lonlat(x, y).ok()?;
                lon = [lon[0].min(a), lon[1].max(a)];
                lat = [lat[0].min(b), lat[1].max(b)];
            }
        }
        let inside = |p: &[f64; 2]| p[0] >= x0 && p[0] <= x1 && p[1] >= y0 && p[1] <= y1;
        let mut lines = Vec::new();
        for (range, other, is_lon) in [(lon, lat, true), (lat, lon, false)] {
            let s = step(range[1] - range[0]);
            let mut v = (range[0] / s).ceil() * s;
            while v <= range[1] {
                let line: Vec<[f64; 2]> = (0..=100)
                    .filter_map(|k| {
                        let w = other[0] + (other[1] - other[0]) * k as f64 / 100.0;
                        let (a, b) = if is_lon { (v, w) } else { (w, v) };
                        map.to_plane(a, b).ok()
                    })
                    .filter(inside)
                    .collect();
                if line.len() >= 2 {
                    let key = |p: &&[f64; 2]| if is_lon { p[1] } else { p[0] };
                    let at = line.iter().min_by(|a, b| key(a).total_cmp(&key(b)))?;
                    let text = if is_lon {
                        degrees(v, s, 'E', 'W')
                    } else {
                        degrees(v, s, 'N', 'S')
                    };
                    let at = scene.at(at[0], at[1]);
                    let pts = line.iter().map(|p| scene.at(p[0], p[1])).collect();
                    lines.push((pts, text, at));
                }
                v += s;
            }
        }
        let l = bar_length(x1 - x0);
        let (m, h) = ((x1 - x0) / 20.0, (y1 - y0) / 20.0);
        let (bx0, by) = (x0 + m, y1 - 1.5 * h);
        let words = if l >= 1000.0 {
            format!("{} km", l / 1000.0)
        } else {
            format!("{l} m")
        };
        let bar = (
            [
                scene.at(bx0, by + 0.25 * h),
                scene.at(bx0, by),
                scene.at(bx0 + l, by),
                scene.at(bx0 + l, by + 0.25 * h),
            ],
            words,
            scene.at(bx0, by + 0.9 * h),
        );
        // A label that would crowd an earlier one or the scale bar is left out (its line stays).
        let (w, h) = scene.at(x1 - x0, y1 - y0);
        let near = |a: (f64, f64), b: (f64, f64)| {
            (a.0 - b.0).abs() < 0.12 * w && (a.1 - b.1).abs() < 0.05 * h
        };
        let mut placed: Vec<(f64, f64)> = vec![bar.2, bar.0[1], bar.0[2]];
        for line in lines.iter_mut() {
            if placed.iter().any(|p| near(*p, line.2)) {
                line.1.clear();
            } else {
                placed.push(line.2);
            }
        }
        Some(Graticule { lines, bar })
    }

    /// The lines (light, under the land).
    pub(super) fn draw_lines<DB: DrawingBackend>(
        &self,
        chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    ) -> Drawn {
        let colour = RGBColor(120, 130, 170).mix(0.5);
        chart
            .draw_series(
                self.lines
                    .iter()
                    .map(|(pts, ..)| PathElement::new(pts.clone(), colour.stroke_width(1))),
            )
            .map_err(e2s)?;
        Ok(())
    }

    /// The labels in degrees and the scale bar (over the land).
    pub(super) fn draw_labels<DB: DrawingBackend>(
        &self,
        chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    ) -> Drawn {
        let label = font(11).color(&RGBColor(70, 80, 130));
        chart
            .draw_series(
                self.lines
                    .iter()
                    .filter(|(_, text, _)| !text.is_empty())
                    .map(|(_, text, at)| Text::new(text.clone(), *at, label.clone())),
            )
            .map_err(e2s)?;
        let (bar, words, at) = &self.bar;
        chart
            .draw_series(std::iter::once(PathElement::new(
                bar.to_vec(),
                BLACK.stroke_width(2),
            )))
            .map_err(e2s)?;
        chart
            .draw_series(std::iter::once(Text::new(words.clone(), *at, font(12))))
            .map_err(e2s)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Steps and bars by hand: 0.3 degrees of longitude in lines of 0.1 (three lines), 2.2
    /// degrees in 0.5; a 110 km map gets a 20 km bar, a 3.2 km map 500 m; labels carry the
    /// hemisphere.
    #[test]
    fn round_steps_bars_and_labels() {
        assert_eq!(step(0.3), 0.1);
        assert_eq!(step(2.2), 0.5);
        assert_eq!(step(0.04), 0.01);
        assert_eq!(bar_length(110_000.0), 20_000.0);
        assert_eq!(bar_length(3_200.0), 500.0);
        assert_eq!(degrees(4.65, 0.05, 'E', 'W'), "4.65°E");
        assert_eq!(degrees(-4.7, 0.1, 'E', 'W'), "4.7°W");
        assert_eq!(degrees(60.0, 1.0, 'N', 'S'), "60°N");
    }
}
