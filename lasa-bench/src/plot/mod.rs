//! Figures with `plotters`: the learned field (paper Fig. 5, [`FieldFigure`]; its streamlines
//! are [`crate::streamlines`]'s), box plots (Fig. 6, [`BoxFigure`]; quartiles from
//! [`crate::stats`]), paths in more than two dimensions ([`ProjectionFigure`]) and the ablation scatter charts ([`ScatterFigure`]), one file each. Text
//! uses the bundled DejaVu Sans (no system font library needed). Every figure is written as
//! PNG and SVG, each atomically.

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;

mod boxes;
mod field;
mod projections;
mod scatter;

pub use boxes::{BoxChart, BoxFigure, BoxGroup, box_panel};
pub use field::FieldFigure;
pub use projections::ProjectionFigure;
pub use scatter::{LabelledPoint, ScatterFigure, labelled_scatter};

static FONT: Once = Once::new();

/// Registers the embedded DejaVu Sans as plotters' `sans-serif` family (once per process).
fn ensure_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/DejaVuSans.ttf");
        // The bundled file is a valid TrueType font; a failure would only mean no text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, bytes);
    });
}

/// Something that can draw itself on any plotters backend.
pub trait Figure {
    /// Draws on `root` (already filled white).
    ///
    /// # Errors
    /// Drawing failures.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// Writes `figure` to `stem.png` and `stem.svg` (atomically: a temporary sibling, then a
/// rename). Returns the two paths.
///
/// # Errors
/// Drawing or file errors, naming the file.
pub fn write_figure(stem: &Path, size: (u32, u32), figure: &impl Figure) -> Result<[PathBuf; 2]> {
    ensure_font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    let dir = png.parent().unwrap_or(Path::new("."));
    let name = png
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "figure".into());
    let tmp = dir.join(format!(".{name}.{}.tmp.png", std::process::id()));
    {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        figure.draw(&root)?;
        root.present()
            .map_err(|e| anyhow!("cannot write {}: {e}", png.display()))?;
    }
    std::fs::rename(&tmp, &png).with_context(|| format!("cannot write {}", png.display()))?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        figure.draw(&root)?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    diffeo_ds::write_atomically(&svg, text.as_bytes())?;
    Ok([png, svg])
}

/// Draws `chart`'s series labels at `position` in a white box with a black border, in a
/// sans-serif font of `font_size` (the legend of every figure here).
///
/// # Errors
/// A drawing failure.
pub fn draw_legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    font_size: u32,
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    DB::ErrorType: 'static,
    CT: plotters::coord::CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", font_size))
        .draw()
        .map_err(de)
}

/// Converts a plotters drawing error to anyhow.
pub fn de<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> anyhow::Error {
    anyhow!("drawing failed: {e}")
}

/// Viridis colour map at u ∈ [0, 1] (piecewise-linear through nine anchors of matplotlib's map).
pub fn viridis(u: f64) -> RGBColor {
    const C: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let u = if u.is_finite() {
        u.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = u * (C.len() - 1) as f64;
    let i = (s.floor() as usize).min(C.len() - 2);
    let f = s - i as f64;
    let lerp = |a: u8, b: u8| (f64::from(a) + f * (f64::from(b) - f64::from(a))).round() as u8;
    RGBColor(
        lerp(C[i].0, C[i + 1].0),
        lerp(C[i].1, C[i + 1].1),
        lerp(C[i].2, C[i + 1].2),
    )
}
