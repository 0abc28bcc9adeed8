//! Charts: the training losses (the paper's Figure 2) and histograms of per-state cost
//! differences.

use super::render::*;
use crate::Result;
use crate::train::observers::LossCurve;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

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

/// A vehicle's velocity along its route, one series per trajectory: `(time (s), value (m/s))`.
pub struct SpeedSeries {
    /// Legend label.
    pub label: String,
    /// Line colour.
    pub color: RGBColor,
    /// `(time, |v - v_s|)`: the velocity lag ([`crate::model::vehicle::Dynamics::steady_velocity`]).
    pub lag: Vec<(f64, f64)>,
    /// `(time, |v|)`: the speed over ground.
    pub speed: Vec<(f64, f64)>,
}

/// The dynamic vehicle's velocity lag along its routes: the speed over ground (left) and the
/// gap `|v - v_s|` between its velocity and the steady velocity of the thrust it applies
/// (right, log scale), against the time in hours, minutes or seconds (whichever spans at least
/// two).
pub fn velocity_lag_figure(series: &[SpeedSeries], stem: &Path) -> Result<[PathBuf; 2]> {
    let last = (series.iter())
        .flat_map(|s| s.lag.last().map(|p| p.0))
        .fold(0.0f64, f64::max);
    let (scale, unit) = time_unit(last);
    let in_unit = move |t: f64| t / scale;
    let end = in_unit(last).max(1e-3);
    let x_desc = format!("time ({unit})");
    let decimals = if end >= 10.0 { 0 } else { 1 };
    let top = (series.iter())
        .flat_map(|s| s.speed.iter().map(|p| p.1))
        .fold(0.0f64, f64::max)
        .max(0.1);
    let lags: Vec<f64> = (series.iter())
        .flat_map(|s| s.lag.iter().map(|p| p.1))
        .filter(|v| *v > 0.0)
        .collect();
    let lo = lags.iter().cloned().fold(f64::INFINITY, f64::min).max(1e-6);
    let hi = lags.iter().cloned().fold(0.0, f64::max).max(lo * 10.0);
    let series_points = |p: usize| {
        (series.iter()).flat_map(move |s| {
            let v = if p == 0 { &s.speed } else { &s.lag };
            v.iter().filter(move |q| p == 0 || q.1 > 0.0).map(move |q| {
                let y = if p == 0 { q.1 } else { q.1.log10() };
                (in_unit(q.0), y)
            })
        })
    };
    let corner = [
        emptiest_corner(
            series_points(0),
            [0.0, end],
            [0.0, top * 1.25],
            (0.4, 0.3),
            None,
        ),
        emptiest_corner(
            series_points(1),
            [0.0, end],
            [(lo * 0.8).log10(), (hi * 1.5).log10()],
            (0.4, 0.3),
            None,
        ),
    ];
    render!(stem, (1040, 420), |root| {
        let panels = root.split_evenly((1, 2));
        let mut speed = ChartBuilder::on(&panels[0])
            .caption("Speed over ground", font(18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..end, 0.0..top * 1.25)
            .map_err(e2s)?;
        speed
            .configure_mesh()
            .x_desc(&x_desc)
            .y_desc("speed (m/s)")
            .label_style(font(13))
            .axis_desc_style(font(15))
            .x_label_formatter(&|v| format!("{v:.decimals$}"))
            .y_label_formatter(&|v| format!("{v:.1}"))
            .draw()
            .map_err(e2s)?;
        let mut lag = ChartBuilder::on(&panels[1])
            .caption("Velocity lag |v - v_s|", font(18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..end, (lo * 0.8..hi * 1.5).log_scale())
            .map_err(e2s)?;
        lag.configure_mesh()
            .x_desc(&x_desc)
            .y_desc("lag (m/s)")
            .label_style(font(13))
            .axis_desc_style(font(15))
            .x_label_formatter(&|v| format!("{v:.decimals$}"))
            .y_label_formatter(&|v| format!("{}", (v * 1e6).round() / 1e6))
            .draw()
            .map_err(e2s)?;
        for s in series {
            let color = s.color;
            let key = move |(x, y): (i32, i32)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            };
            let line = (s.speed.iter()).map(|q| (in_unit(q.0), q.1));
            speed
                .draw_series(LineSeries::new(line, color.stroke_width(2)))
                .map_err(e2s)?
                .label(&s.label)
                .legend(key);
            let line = (s.lag.iter())
                .filter(|q| q.1 > 0.0)
                .map(|q| (in_unit(q.0), q.1));
            lag.draw_series(LineSeries::new(line, color.stroke_width(2)))
                .map_err(e2s)?
                .label(&s.label)
                .legend(key);
        }
        legend_at(&mut speed, 13, 0.8, corner[0].clone())?;
        legend_at(&mut lag, 13, 0.8, corner[1].clone())?;
        Ok(())
    })
}
