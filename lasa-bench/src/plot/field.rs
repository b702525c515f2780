//! The field figure (paper Fig. 5): the speed ‖f‖ as a viridis background with a colour bar,
//! white streamlines ([`crate::streamlines`]) with arrowheads, the demonstrations, the
//! reproductions and the target.

use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, de, viridis};
use crate::streamlines::{self, GridField};

/// The data of a Fig. 5-style field picture.
pub struct FieldFigure<'a> {
    /// Title.
    pub title: String,
    /// Plot box: x range and y range.
    pub bounds: ([f64; 2], [f64; 2]),
    /// Grid resolution (n × n samples of f).
    pub n: usize,
    /// f on the grid, row-major over (iy, ix), each [fx, fy].
    pub grid: &'a [[f64; 2]],
    /// Demonstrations (dashed blue).
    pub demos: &'a [Vec<[f64; 2]>],
    /// Reproductions (solid red).
    pub repros: &'a [Vec<[f64; 2]>],
    /// The target x*.
    pub target: [f64; 2],
}

impl FieldFigure<'_> {
    /// The grid of f, interpolated bilinearly.
    fn field(&self) -> GridField<'_> {
        GridField {
            bounds: self.bounds,
            n: self.n,
            grid: self.grid,
        }
    }
}

impl Figure for FieldFigure<'_> {
    /// Draws the figure: speed background, streamlines with arrowheads, demos, reproductions,
    /// target, legend and a colour bar.
    ///
    /// # Errors
    /// Drawing failures.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (main, bar) = root.split_horizontally(root.dim_in_pixel().0 - 120);
        let ([x0, x1], [y0, y1]) = self.bounds;
        let speeds: Vec<f64> = self.grid.iter().map(|f| f[0].hypot(f[1])).collect();
        // Colour scale up to the 98th percentile, so one fast corner does not wash out the rest.
        let mut sorted: Vec<f64> = speeds.iter().copied().filter(|s| s.is_finite()).collect();
        sorted.sort_by(f64::total_cmp);
        let vmax = sorted
            .get((sorted.len() * 98 / 100).min(sorted.len().saturating_sub(1)))
            .copied()
            .unwrap_or(0.0)
            .max(1e-12);
        let mut chart = ChartBuilder::on(&main)
            .caption(&self.title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(de)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x₁ (normalised)")
            .y_desc("x₂ (normalised)")
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(de)?;
        let n = self.n;
        let (dx, dy) = ((x1 - x0) / (n - 1) as f64, (y1 - y0) / (n - 1) as f64);
        chart
            .draw_series((0..n * n).map(|k| {
                let (i, j) = (k % n, k / n);
                let (cx, cy) = (x0 + i as f64 * dx, y0 + j as f64 * dy);
                Rectangle::new(
                    [
                        ((cx - dx / 2.0).max(x0), (cy - dy / 2.0).max(y0)),
                        ((cx + dx / 2.0).min(x1), (cy + dy / 2.0).min(y1)),
                    ],
                    viridis(speeds[k] / vmax).filled(),
                )
            }))
            .map_err(de)?;
        let stream = RGBAColor(255, 255, 255, 0.55);
        let field = self.field();
        for line in streamlines::from_seed_grid(|p| field.at(p), self.bounds, self.target) {
            chart
                .draw_series(LineSeries::new(
                    line.iter().copied(),
                    stream.stroke_width(1),
                ))
                .map_err(de)?;
            // Arrowhead at the middle of the line, pointing along it.
            let m = line.len() / 2;
            let (a, b) = (line[m - 1], line[m]);
            let (ux, uy) = (b.0 - a.0, b.1 - a.1);
            let l = ux.hypot(uy).max(1e-12);
            let (ux, uy) = (ux / l, uy / l);
            let s = 0.012 * (x1 - x0);
            let wing = |sgn: f64| {
                (
                    b.0 - s * ux + sgn * 0.5 * s * uy,
                    b.1 - s * uy - sgn * 0.5 * s * ux,
                )
            };
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![wing(1.0), b, wing(-1.0)],
                    stream.stroke_width(1),
                )))
                .map_err(de)?;
        }
        let blue = RGBColor(40, 90, 255);
        for (k, d) in self.demos.iter().enumerate() {
            let s = chart
                .draw_series(DashedLineSeries::new(
                    d.iter().map(|p| (p[0], p[1])),
                    6,
                    4,
                    blue.stroke_width(2),
                ))
                .map_err(de)?;
            if k == 0 {
                s.label("demonstrations").legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 8, y)], blue.stroke_width(2))
                });
            }
        }
        for (k, r) in self.repros.iter().enumerate() {
            let s = chart
                .draw_series(LineSeries::new(
                    r.iter().map(|p| (p[0], p[1])),
                    RED.stroke_width(2),
                ))
                .map_err(de)?;
            if k == 0 {
                s.label("reproductions").legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2))
                });
            }
        }
        chart
            .draw_series(std::iter::once(Cross::new(
                (self.target[0], self.target[1]),
                9,
                BLACK.stroke_width(3),
            )))
            .map_err(de)?
            .label("target x*")
            .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(2)));
        super::draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, 15)?;
        colour_bar(
            &bar,
            0.0,
            vmax,
            "speed ‖f(x)‖ (normalised units/s, clipped at 98th pct)",
        )
    }
}

/// A vertical viridis colour bar from `lo` to `hi` with an axis and a label.
fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lo: f64,
    hi: f64,
    label: &str,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .margin_top(46)
        .margin_bottom(57)
        .margin_right(10)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(de)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(label)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()
        .map_err(de)?;
    let k = 100;
    chart
        .draw_series((0..k).map(|i| {
            let a = lo + (hi - lo) * i as f64 / k as f64;
            let b = lo + (hi - lo) * (i + 1) as f64 / k as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                viridis((i as f64 + 0.5) / k as f64).filled(),
            )
        }))
        .map_err(de)?;
    Ok(())
}
