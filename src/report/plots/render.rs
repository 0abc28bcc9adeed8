//! The plumbing every figure shares: the compiled-in font (embedded in the SVG files as a
//! data URL), text styles, legends placed where they hide no data, the colour bar, and the
//! rendering of one drawing body to PNG and SVG.

use crate::fsutil::write_atomic;
use crate::{Error, Result};
use base64::Engine;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use std::path::{Path, PathBuf};
use std::sync::Once;

/// Font family name used by every figure.
pub const FONT: &str = "DejaVu Sans";
static FONT_BYTES: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

pub(super) fn register_font() {
    REGISTER.call_once(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES)
            .unwrap_or_else(|_| panic!("the compiled-in font is valid"));
    });
}

pub(super) type Drawn = std::result::Result<(), String>;

pub(super) fn e2s<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// The legend of a chart: labels of `size` pt on a white box of opacity `opacity`, framed.
pub(super) fn legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    size: u32,
    opacity: f64,
) -> std::result::Result<(), String> {
    legend_at(chart, size, opacity, SeriesLabelPosition::UpperRight)
}

/// As [`legend`], in the corner `position`.
pub(super) fn legend_at<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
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
/// fewest of `points`, other than `taken` (a scale bar's): where a legend hides the least data.
pub(super) fn emptiest_corner(
    points: impl Iterator<Item = (f64, f64)> + Clone,
    x: [f64; 2],
    y: [f64; 2],
    share: (f64, f64),
    taken: Option<SeriesLabelPosition>,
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
        .filter(|(pos, ..)| Some(pos) != taken.as_ref())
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
        $crate::report::plots::render::render_both(
            $stem,
            $size,
            |$root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>| -> $crate::report::plots::render::Drawn { $body },
            |$root: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>| -> $crate::report::plots::render::Drawn { $body },
        )
    };
}

/// Renders `png_draw` to `stem.png` and `svg_draw` to `stem.svg` (atomically); returns both
/// paths. Use through the `render!` macro, which gives both the same body.
pub(super) fn render_both<F, G>(
    stem: &Path,
    size: (u32, u32),
    png_draw: F,
    svg_draw: G,
) -> Result<[PathBuf; 2]>
where
    F: Fn(&DrawingArea<BitMapBackend<'_>, Shift>) -> Drawn,
    G: Fn(&DrawingArea<SVGBackend<'_>, Shift>) -> Drawn,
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
pub(super) fn embed_font(svg: &str) -> String {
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

pub(super) fn font(size: u32) -> TextStyle<'static> {
    TextStyle::from((FONT, size).into_font()).color(&BLACK)
}

pub(super) fn colorbar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lo: f64,
    hi: f64,
    desc: &str,
) -> Drawn {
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

/// The unit in which to show times up to `t` (s): `(seconds per unit, its name)`; seconds up
/// to 2 minutes, minutes up to 2 hours, hours beyond.
pub(super) fn time_unit(t: f64) -> (f64, &'static str) {
    if t >= 7200.0 {
        (3600.0, "h")
    } else if t >= 120.0 {
        (60.0, "min")
    } else {
        (1.0, "s")
    }
}

/// `t = 2.5 s`, or in minutes or hours for long horizons ([`time_unit`]).
pub(super) fn time_caption(t: f64) -> String {
    let (scale, unit) = time_unit(t);
    format!("t = {:.1} {unit}", t / scale)
}

pub(super) fn arrow(from: (f64, f64), angle: f64, len: f64) -> Vec<(f64, f64)> {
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
