//! Labelled log–log scatter charts (the solver and architecture ablations: error against
//! time).

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, de};

/// A labelled point of a scatter chart.
pub struct LabelledPoint {
    /// Text beside the point.
    pub label: String,
    /// x value (> 0, log axis).
    pub x: f64,
    /// y value (> 0, log axis).
    pub y: f64,
}

/// A log–log scatter with a text label beside every point (the solver and architecture
/// ablations: error against time).
///
/// # Errors
/// Drawing failures.
pub fn labelled_scatter<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    x_desc: &str,
    y_desc: &str,
    points: &[LabelledPoint],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let ok = |v: f64| v.is_finite() && v > 0.0;
    let span = |f: fn(&LabelledPoint) -> f64| {
        let lo = points
            .iter()
            .map(f)
            .filter(|&v| ok(v))
            .fold(f64::INFINITY, f64::min);
        let hi = points.iter().map(f).filter(|&v| ok(v)).fold(0.0, f64::max);
        if lo.is_finite() && hi > 0.0 {
            (lo / 3.0, hi * 3.0)
        } else {
            (1e-6, 1.0)
        }
    };
    let (xl, xh) = span(|p| p.x);
    let (yl, yh) = span(|p| p.y);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(75)
        .build_cartesian_2d((xl..xh).log_scale(), (yl..yh).log_scale())
        .map_err(de)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&|x| format!("{x:.0e}"))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(de)?;
    let colour = RGBColor(40, 90, 200);
    for p in points.iter().filter(|p| ok(p.x) && ok(p.y)) {
        chart
            .draw_series([Circle::new((p.x, p.y), 5, colour.filled())])
            .map_err(de)?;
        chart
            .draw_series([Text::new(
                p.label.clone(),
                (p.x * 1.12, p.y),
                ("sans-serif", 14).into_font(),
            )])
            .map_err(de)?;
    }
    Ok(())
}

/// A figure of one [`labelled_scatter`].
pub struct ScatterFigure {
    /// Title.
    pub title: String,
    /// x-axis description.
    pub x_desc: String,
    /// y-axis description.
    pub y_desc: String,
    /// The points.
    pub points: Vec<LabelledPoint>,
}

impl Figure for ScatterFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        labelled_scatter(root, &self.title, &self.x_desc, &self.y_desc, &self.points)
    }
}
