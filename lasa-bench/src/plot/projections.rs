//! Demonstrations and reproductions of data in more than two dimensions, as three panels of
//! coordinate pairs (the first three coordinates: 1–2, 1–3, 2–3).

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, de};

/// Paths in ℝᵈ (d ≥ 3), `T × d` row-major each, drawn as projections on coordinate pairs.
pub struct ProjectionFigure<'a> {
    /// The figure's title.
    pub title: String,
    /// Coordinates per point (at least 3).
    pub dim: usize,
    /// The coordinates' names (the axis labels).
    pub columns: &'a [String],
    /// Demonstrations (dashed blue).
    pub demos: &'a [Vec<f64>],
    /// Reproductions (solid red).
    pub repros: &'a [Vec<f64>],
    /// The target (a black cross).
    pub target: &'a [f64],
}

impl Figure for ProjectionFigure<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let d = self.dim;
        let (top, body) = root.split_vertically(40);
        top.titled(&self.title, ("sans-serif", 20)).map_err(de)?;
        for (panel, (a, b)) in body
            .split_evenly((1, 3))
            .iter()
            .zip([(0, 1), (0, 2), (1, 2)])
        {
            let points = self
                .demos
                .iter()
                .chain(self.repros)
                .flat_map(|p| p.chunks_exact(d));
            let (mut lo, mut hi) = (
                [self.target[a], self.target[b]],
                [self.target[a], self.target[b]],
            );
            for q in points {
                lo = [lo[0].min(q[a]), lo[1].min(q[b])];
                hi = [hi[0].max(q[a]), hi[1].max(q[b])];
            }
            let m = 0.08 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-6);
            let mut chart = ChartBuilder::on(panel)
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(55)
                .build_cartesian_2d(lo[0] - m..hi[0] + m, lo[1] - m..hi[1] + m)
                .map_err(de)?;
            chart
                .configure_mesh()
                .x_desc(self.columns[a].as_str())
                .y_desc(self.columns[b].as_str())
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(de)?;
            let along = |p: &Vec<f64>| -> Vec<(f64, f64)> {
                p.chunks_exact(d).map(|q| (q[a], q[b])).collect()
            };
            for (i, p) in self.demos.iter().enumerate() {
                let s = chart
                    .draw_series(DashedLineSeries::new(along(p), 6, 4, BLUE.stroke_width(2)))
                    .map_err(de)?;
                if i == 0 {
                    s.label("demonstrations").legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], BLUE.stroke_width(2))
                    });
                }
            }
            for (i, p) in self.repros.iter().enumerate() {
                let s = chart
                    .draw_series(LineSeries::new(along(p), RED.stroke_width(1)))
                    .map_err(de)?;
                if i == 0 {
                    s.label("reproductions").legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], RED.stroke_width(2))
                    });
                }
            }
            chart
                .draw_series(std::iter::once(Cross::new(
                    (self.target[a], self.target[b]),
                    6,
                    BLACK.stroke_width(2),
                )))
                .map_err(de)?;
            super::draw_legend(&mut chart, SeriesLabelPosition::MiddleRight, 12)?;
        }
        Ok(())
    }
}
