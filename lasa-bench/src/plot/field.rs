//! The field figure (paper Fig. 5): the speed ‖f‖ as a viridis background, white streamlines
//! ([`crate::streamlines`]) with arrowheads, the demonstrations, the reproductions and the
//! target. One [`FieldPanel`] draws all of it; [`FieldFigure`] is one panel with axes, a
//! legend and a colour bar (`odemorph train`'s `field.png`), [`FieldGrid`] many small panels
//! titled by shape (`odemorph fields-grid`), on white with grey streamlines
//! ([`Background::Plain`]).

use anyhow::{Context, Result};
use diffeo_ds::{DiffeoDs, JacobianMode};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, de, viridis};
use crate::streamlines::{self, GridField};

/// One learned field with what is drawn on it, in model (normalised) coordinates.
#[derive(Debug, Clone)]
pub struct FieldPanel {
    /// Plot box: x range and y range.
    pub bounds: ([f64; 2], [f64; 2]),
    /// Grid resolution (n × n samples of f).
    pub n: usize,
    /// f on the grid, row-major over (iy, ix), each [fx, fy].
    pub grid: Vec<[f64; 2]>,
    /// Demonstrations (dashed blue).
    pub demos: Vec<Vec<[f64; 2]>>,
    /// Reproductions (solid red).
    pub repros: Vec<Vec<[f64; 2]>>,
    /// The target x*.
    pub target: [f64; 2],
}

/// How a [`FieldPanel`] is drawn: the sizes that differ between one large figure and a grid of
/// small ones.
#[derive(Debug, Clone, Copy)]
pub struct PanelStyle {
    /// Title font size (px).
    pub title_font: u32,
    /// Tick labels and axis descriptions (else a plain frame).
    pub axes: bool,
    /// The legend of demonstrations, reproductions and target.
    pub legend: bool,
    /// Stroke width of demonstrations and reproductions (px).
    pub path_width: u32,
    /// Dash and gap of the demonstrations (px).
    pub dash: (u32, u32),
    /// Half-size of the target's cross (px).
    pub cross: u32,
    /// Margin around the panel (px).
    pub margin: u32,
    /// What lies under the streamlines.
    pub background: Background,
}

/// The background of a [`FieldPanel`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Background {
    /// The speed ‖f‖ in viridis up to [`FieldPanel::speed_scale`], white streamlines.
    Speed,
    /// White, grey streamlines: a grid of many panels stays a small PNG (the speed's colours
    /// and the streamlines blended into them make a grid of 30 panels several times larger).
    Plain,
}

impl PanelStyle {
    /// The single figure's: axes, legend, 2-px paths.
    pub const FIGURE: Self = Self {
        title_font: 22,
        axes: true,
        legend: true,
        path_width: 2,
        dash: (6, 4),
        cross: 9,
        margin: 12,
        background: Background::Speed,
    };

    /// A grid panel's: a frame, no legend, 1-px paths.
    pub const GRID: Self = Self {
        title_font: 17,
        axes: false,
        legend: false,
        path_width: 1,
        dash: (4, 3),
        cross: 5,
        margin: 5,
        background: Background::Plain,
    };
}

impl FieldPanel {
    /// Grid resolution of [`FieldPanel::of_model`] (n × n samples of f).
    pub const GRID_N: usize = 80;

    /// The panel of `ds` with these paths: the box around the paths and the target with a
    /// margin of 12 % of its larger side on every side, f sampled on a
    /// [`GRID_N`](Self::GRID_N)² grid over it (tangent push-forward).
    ///
    /// # Errors
    /// A model that is not planar; a failed evaluation of f.
    pub fn of_model(
        ds: &DiffeoDs,
        demos: Vec<Vec<[f64; 2]>>,
        repros: Vec<Vec<[f64; 2]>>,
    ) -> Result<Self> {
        anyhow::ensure!(
            ds.dim() == 2,
            "a field panel needs a planar model, not d = {}",
            ds.dim()
        );
        let target = [ds.target()[0], ds.target()[1]];
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in demos.iter().chain(&repros).flatten().chain([&target]) {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-3);
        let margin = 0.12 * span;
        let bounds = (
            [lo[0] - margin, hi[0] + margin],
            [lo[1] - margin, hi[1] + margin],
        );
        let n = Self::GRID_N;
        let mut xs = Vec::with_capacity(2 * n * n);
        for j in 0..n {
            for i in 0..n {
                xs.push(bounds.0[0] + (bounds.0[1] - bounds.0[0]) * i as f64 / (n - 1) as f64);
                xs.push(bounds.1[0] + (bounds.1[1] - bounds.1[0]) * j as f64 / (n - 1) as f64);
            }
        }
        let f = ds
            .velocities(&xs, JacobianMode::Tangent)
            .context("evaluating the field on the plot grid")?;
        Ok(Self {
            bounds,
            n,
            grid: f.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
            demos,
            repros,
            target,
        })
    }

    /// The grid of f, interpolated bilinearly.
    fn field(&self) -> GridField<'_> {
        GridField {
            bounds: self.bounds,
            n: self.n,
            grid: &self.grid,
        }
    }

    /// The top of the colour scale: the 98th percentile of the speed on the grid, so one fast
    /// corner does not wash out the rest.
    pub fn speed_scale(&self) -> f64 {
        let mut sorted: Vec<f64> = self
            .grid
            .iter()
            .map(|f| f[0].hypot(f[1]))
            .filter(|s| s.is_finite())
            .collect();
        sorted.sort_by(f64::total_cmp);
        sorted
            .get((sorted.len() * 98 / 100).min(sorted.len().saturating_sub(1)))
            .copied()
            .unwrap_or(0.0)
            .max(1e-12)
    }

    /// Draws the panel on `area` with `title`: speed background (up to
    /// [`speed_scale`](Self::speed_scale)), streamlines with arrowheads, demonstrations,
    /// reproductions, target and, if the style says so, axes and a legend.
    ///
    /// # Errors
    /// Drawing failures.
    pub fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        title: &str,
        style: &PanelStyle,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let ([x0, x1], [y0, y1]) = self.bounds;
        let vmax = self.speed_scale();
        let (x_area, y_area) = if style.axes { (45, 60) } else { (0, 0) };
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", style.title_font))
            .margin(style.margin)
            .x_label_area_size(x_area)
            .y_label_area_size(y_area)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(de)?;
        if style.axes {
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc("x₁ (normalised)")
                .y_desc("x₂ (normalised)")
                .label_style(("sans-serif", 15))
                .axis_desc_style(("sans-serif", 17))
                .draw()
                .map_err(de)?;
        }
        let n = self.n;
        let (dx, dy) = ((x1 - x0) / (n - 1) as f64, (y1 - y0) / (n - 1) as f64);
        let stream = match style.background {
            Background::Speed => {
                chart
                    .draw_series((0..n * n).map(|k| {
                        let (i, j) = (k % n, k / n);
                        let (cx, cy) = (x0 + i as f64 * dx, y0 + j as f64 * dy);
                        let f = self.grid[k];
                        Rectangle::new(
                            [
                                ((cx - dx / 2.0).max(x0), (cy - dy / 2.0).max(y0)),
                                ((cx + dx / 2.0).min(x1), (cy + dy / 2.0).min(y1)),
                            ],
                            viridis(f[0].hypot(f[1]) / vmax).filled(),
                        )
                    }))
                    .map_err(de)?;
                RGBAColor(255, 255, 255, 0.55)
            }
            Background::Plain => RGBAColor(150, 150, 150, 1.0),
        };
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
        let width = style.path_width;
        for (k, d) in self.demos.iter().enumerate() {
            let s = chart
                .draw_series(DashedLineSeries::new(
                    d.iter().map(|p| (p[0], p[1])),
                    style.dash.0,
                    style.dash.1,
                    DEMO_BLUE.stroke_width(width),
                ))
                .map_err(de)?;
            if k == 0 {
                s.label("demonstrations").legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 8, y)], DEMO_BLUE.stroke_width(width))
                });
            }
        }
        for (k, r) in self.repros.iter().enumerate() {
            let s = chart
                .draw_series(LineSeries::new(
                    r.iter().map(|p| (p[0], p[1])),
                    RED.stroke_width(width),
                ))
                .map_err(de)?;
            if k == 0 {
                s.label("reproductions").legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(width))
                });
            }
        }
        chart
            .draw_series(std::iter::once(Cross::new(
                (self.target[0], self.target[1]),
                style.cross,
                BLACK.stroke_width(width + 1),
            )))
            .map_err(de)?
            .label("target x*")
            .legend(move |(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(width)));
        if style.legend {
            super::draw_legend(&mut chart, SeriesLabelPosition::UpperLeft, 15)?;
        }
        if !style.axes {
            chart
                .plotting_area()
                .draw(&Rectangle::new([(x0, y0), (x1, y1)], BLACK.stroke_width(1)))
                .map_err(de)?;
        }
        Ok(())
    }
}

/// The demonstrations' blue.
const DEMO_BLUE: RGBColor = RGBColor(40, 90, 255);

/// A Fig. 5-style picture of one learned field: the panel with axes and a legend, and its
/// colour bar.
#[derive(Debug, Clone)]
pub struct FieldFigure {
    /// Title.
    pub title: String,
    /// The field and its paths.
    pub panel: FieldPanel,
}

impl Figure for FieldFigure {
    /// Draws the panel ([`PanelStyle::FIGURE`]) and a colour bar beside it.
    ///
    /// # Errors
    /// Drawing failures.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (main, bar) = root.split_horizontally(root.dim_in_pixel().0 - 120);
        self.panel.draw(&main, &self.title, &PanelStyle::FIGURE)?;
        colour_bar(
            &bar,
            0.0,
            self.panel.speed_scale(),
            "speed ‖f(x)‖ (normalised units/s, clipped at 98th pct)",
        )
    }
}

/// Many learned fields side by side (paper Fig. 5: every LASA shape), each a
/// [`PanelStyle::GRID`] panel titled by its name, [`COLUMNS`](Self::COLUMNS) to a row, under
/// a header with the title and the key.
#[derive(Debug, Clone)]
pub struct FieldGrid {
    /// The header's first line.
    pub title: String,
    /// (panel title, panel), in reading order.
    pub panels: Vec<(String, FieldPanel)>,
}

impl FieldGrid {
    /// Panels per row (fewer if there are fewer panels).
    pub const COLUMNS: usize = 6;
    /// One panel's size in pixels (width, height).
    pub const PANEL: (u32, u32) = (300, 290);
    /// The header's height in pixels.
    pub const HEADER: u32 = 50;

    /// Panels per row and rows.
    pub fn layout(&self) -> (usize, usize) {
        let n = self.panels.len().max(1);
        let columns = n.min(Self::COLUMNS);
        (columns, n.div_ceil(columns))
    }

    /// The figure's size in pixels: the panels' and the header's (30 shapes: 1800 × 1500).
    pub fn size(&self) -> (u32, u32) {
        let (columns, rows) = self.layout();
        (
            Self::PANEL.0 * columns as u32,
            Self::HEADER + Self::PANEL.1 * rows as u32,
        )
    }
}

impl Figure for FieldGrid {
    /// Draws the header (title; the key of the paths) and the panels row by row; spare cells
    /// of the last row stay white.
    ///
    /// # Errors
    /// Drawing failures.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (header, body) = root.split_vertically(Self::HEADER);
        let text = |size| ("sans-serif", size).into_font().color(&BLACK);
        header
            .draw(&Text::new(self.title.as_str(), (10, 6), text(20)))
            .map_err(de)?;
        // The key: a sample of each path, then its meaning.
        let y = 36;
        let mut x = 10;
        let key: [(&str, ShapeStyle, bool); 3] = [
            ("demonstrations", DEMO_BLUE.stroke_width(2), true),
            ("rollouts from their starts", RED.stroke_width(2), false),
            ("target x*", BLACK.stroke_width(2), false),
        ];
        for (label, style, dashed) in key {
            if label.starts_with("target") {
                header
                    .draw(&Cross::new((x + 10, y), 5, style))
                    .map_err(de)?;
            } else if dashed {
                for k in 0..3 {
                    let a = x + 8 * k;
                    header
                        .draw(&PathElement::new(vec![(a, y), (a + 5, y)], style))
                        .map_err(de)?;
                }
            } else {
                header
                    .draw(&PathElement::new(vec![(x, y), (x + 22, y)], style))
                    .map_err(de)?;
            }
            header
                .draw(&Text::new(label, (x + 30, y - 8), text(15)))
                .map_err(de)?;
            let (w, _) = header.estimate_text_size(label, &text(15)).map_err(de)?;
            x += 30 + w as i32 + 24;
        }
        let background = match PanelStyle::GRID.background {
            Background::Speed => {
                "streamlines (white) over the speed ‖f(x)‖ (viridis, each panel up to its own \
                 98th percentile)"
            }
            Background::Plain => "streamlines of the learned field (grey)",
        };
        let background = format!("{background}; model (normalised) coordinates");
        header
            .draw(&Text::new(background.as_str(), (x, y - 8), text(15)))
            .map_err(de)?;
        let (columns, rows) = self.layout();
        let cells = body.split_evenly((rows, columns));
        for ((title, panel), cell) in self.panels.iter().zip(&cells) {
            panel.draw(cell, title, &PanelStyle::GRID)?;
        }
        Ok(())
    }

    /// Yes: on white, the grid's colours are the paths', the streamlines' grey and the text's
    /// greys, so in 64 greys it fits a palette (30 panels: ≈ 0.3 MB instead of ≈ 0.45 MB).
    fn coarse_greys(&self) -> bool {
        true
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
