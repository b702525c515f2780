//! Box plots on a log axis (paper Fig. 6 and the Jacobian ablation): min–max whiskers, the
//! interquartile box and the median ([`crate::stats::quartiles`]).

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, de};
use crate::stats;

/// One group of a box plot: a label and its values.
pub struct BoxGroup {
    /// Label under the box.
    pub label: String,
    /// Values (non-finite ones are ignored).
    pub values: Vec<f64>,
}

/// A box plot panel (min–max whiskers, interquartile box, median line) on a log y axis.
///
/// # Errors
/// Drawing failures.
pub fn box_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    groups: &[BoxGroup],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let qs: Vec<Option<[f64; 5]>> = groups.iter().map(|g| stats::quartiles(&g.values)).collect();
    let positive = |x: f64| x.is_finite() && x > 0.0;
    let lo = qs
        .iter()
        .flatten()
        .map(|q| q[0])
        .filter(|&x| positive(x))
        .fold(f64::INFINITY, f64::min);
    let hi = qs
        .iter()
        .flatten()
        .map(|q| q[4])
        .filter(|&x| positive(x))
        .fold(0.0, f64::max);
    let (lo, hi) = if lo.is_finite() && hi > 0.0 {
        (lo / 1.5, hi * 1.5)
    } else {
        (1e-6, 1.0)
    };
    let n = groups.len();
    let labels: Vec<String> = groups.iter().map(|g| g.label.clone()).collect();
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(75)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), (lo..hi).log_scale())
        .map_err(de)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n.max(1))
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
                labels[i as usize].clone()
            } else {
                String::new()
            }
        })
        .x_label_style(("sans-serif", if n > 6 { 12 } else { 14 }))
        .y_desc(y_desc)
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(de)?;
    let colour = RGBColor(40, 90, 200);
    for (i, q) in qs.iter().enumerate() {
        let Some([mn, q1, md, q3, mx]) = *q else {
            continue;
        };
        let c = i as f64;
        let clamp = |v: f64| v.max(lo);
        chart
            .draw_series([
                Rectangle::new(
                    [(c - 0.3, clamp(q1)), (c + 0.3, clamp(q3))],
                    colour.mix(0.3).filled(),
                ),
                Rectangle::new(
                    [(c - 0.3, clamp(q1)), (c + 0.3, clamp(q3))],
                    colour.stroke_width(1),
                ),
            ])
            .map_err(de)?;
        chart
            .draw_series([
                PathElement::new(
                    vec![(c - 0.3, clamp(md)), (c + 0.3, clamp(md))],
                    RED.stroke_width(2),
                ),
                PathElement::new(vec![(c, clamp(q3)), (c, clamp(mx))], colour.stroke_width(1)),
                PathElement::new(vec![(c, clamp(q1)), (c, clamp(mn))], colour.stroke_width(1)),
                PathElement::new(
                    vec![(c - 0.15, clamp(mx)), (c + 0.15, clamp(mx))],
                    colour.stroke_width(1),
                ),
                PathElement::new(
                    vec![(c - 0.15, clamp(mn)), (c + 0.15, clamp(mn))],
                    colour.stroke_width(1),
                ),
            ])
            .map_err(de)?;
    }
    Ok(())
}

/// One [`box_panel`]: its title, y-axis description and groups.
pub struct BoxChart {
    /// Title.
    pub title: String,
    /// y-axis description.
    pub y_desc: String,
    /// The boxes.
    pub groups: Vec<BoxGroup>,
}

/// A figure of [`box_panel`]s stacked top to bottom, each of the same height.
pub struct BoxFigure(pub Vec<BoxChart>);

impl Figure for BoxFigure {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let draw = |area: &DrawingArea<DB, Shift>, c: &BoxChart| {
            box_panel(area, &c.title, &c.y_desc, &c.groups)
        };
        match self.0.as_slice() {
            [one] => draw(root, one),
            charts => {
                let panels = root.split_evenly((charts.len(), 1));
                charts
                    .iter()
                    .zip(&panels)
                    .try_for_each(|(c, area)| draw(area, c))
            }
        }
    }
}
