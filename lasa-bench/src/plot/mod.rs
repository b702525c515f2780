//! Figures with `plotters`: the learned field (paper Fig. 5, [`FieldFigure`], and a grid of
//! them, [`FieldGrid`]; their streamlines are [`crate::streamlines`]'s), box plots (Fig. 6,
//! [`BoxFigure`]; quartiles from [`crate::stats`]), paths in more than two dimensions
//! ([`ProjectionFigure`]) and the ablation scatter charts ([`ScatterFigure`]), one file each.
//! Text uses the bundled DejaVu Sans (no system font library needed). Every figure is written
//! as PNG and SVG, each atomically; the grid of fields ([`FieldGrid`]) as PNG alone.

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
pub use field::{Background, FieldFigure, FieldGrid, FieldPanel, PanelStyle};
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

    /// Whether the PNG keeps its greys in 64 levels (each grey rounded to a multiple of 4,
    /// white kept): the text's anti-aliasing alone has some 250 greys, and a figure of few
    /// other colours then fits a palette, a third of the bytes of RGB. No by default.
    fn coarse_greys(&self) -> bool {
        false
    }
}

/// Rounds every grey pixel of `rgb` (r = g = b) to a multiple of 4, white kept
/// ([`Figure::coarse_greys`]).
fn coarsen_greys(rgb: &mut [u8]) {
    for px in rgb.chunks_exact_mut(3) {
        if px[0] == px[1] && px[1] == px[2] {
            let v = (u16::from(px[0]) + 2) / 4 * 4;
            px.fill(v.min(255) as u8);
        }
    }
}

/// Writes `figure` to `stem.png` ([`write_png`]) and `stem.svg`, each atomically (a
/// temporary sibling, then a rename). Returns the two paths.
///
/// # Errors
/// Drawing or file errors, naming the file.
pub fn write_figure(stem: &Path, size: (u32, u32), figure: &impl Figure) -> Result<[PathBuf; 2]> {
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    write_png(&png, size, figure)?;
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

/// Writes `figure` as a PNG of `size` pixels to `path`, atomically ([`encode_png`]: lossless,
/// as small as the encoder makes it; greys in 64 levels if the figure asks,
/// [`Figure::coarse_greys`]). A figure too large for SVG (a grid of fields has
/// 190 000 background cells) is written with this alone.
///
/// # Errors
/// Drawing or file errors, naming the file.
pub fn write_png(path: &Path, size: (u32, u32), figure: &impl Figure) -> Result<()> {
    ensure_font();
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        figure.draw(&root)?;
        root.present()
            .map_err(|e| anyhow!("cannot draw {}: {e}", path.display()))?;
    }
    if figure.coarse_greys() {
        coarsen_greys(&mut rgb);
    }
    let bytes = encode_png(&rgb, size).with_context(|| format!("encoding {}", path.display()))?;
    diffeo_ds::write_atomically(path, &bytes)?;
    Ok(())
}

/// The PNG of an 8-bit RGB image (`rgb`: row-major, 3 bytes a pixel, `size` = (width,
/// height)): with a palette when it has at most 256 colours (one byte a pixel, unfiltered),
/// else RGB with adaptive filtering; the strongest deflate. Lossless: decoding gives `rgb`.
///
/// # Errors
/// A buffer that is not `width × height × 3` bytes; an encoder failure.
pub fn encode_png(rgb: &[u8], size: (u32, u32)) -> Result<Vec<u8>> {
    let (w, h) = size;
    anyhow::ensure!(
        rgb.len() == w as usize * h as usize * 3,
        "{} bytes are not a {w} × {h} RGB image",
        rgb.len()
    );
    let mut palette: Vec<[u8; 3]> = Vec::new();
    let mut index = std::collections::HashMap::new();
    let mut indexed = Vec::with_capacity(rgb.len() / 3);
    for px in rgb.chunks_exact(3) {
        let c = [px[0], px[1], px[2]];
        let i = *index.entry(c).or_insert_with(|| {
            palette.push(c);
            palette.len() - 1
        });
        if palette.len() > 256 {
            break;
        }
        indexed.push(i as u8);
    }
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, w, h);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_compression(png::Compression::Best);
        let data = if palette.len() <= 256 {
            encoder.set_color(png::ColorType::Indexed);
            encoder.set_palette(palette.concat());
            encoder.set_filter(png::FilterType::NoFilter);
            encoder.set_adaptive_filter(png::AdaptiveFilterType::NonAdaptive);
            &indexed
        } else {
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
            rgb
        };
        let mut writer = encoder.write_header()?;
        writer.write_image_data(data)?;
        writer.finish()?;
    }
    Ok(out)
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

#[cfg(test)]
mod tests {
    use super::{coarsen_greys, encode_png};

    /// Greys go to multiples of 4 (white stays white); colours are left alone.
    #[test]
    fn coarse_greys_round_greys_only() {
        let mut rgb = vec![
            255, 255, 255, 254, 254, 254, 129, 129, 129, 1, 1, 1, 40, 90, 255,
        ];
        coarsen_greys(&mut rgb);
        assert_eq!(
            rgb,
            [
                255, 255, 255, 255, 255, 255, 128, 128, 128, 0, 0, 0, 40, 90, 255
            ]
        );
    }

    /// Decodes a PNG to 8-bit RGB.
    fn decode(bytes: &[u8]) -> (png::ColorType, Vec<u8>) {
        let mut decoder = png::Decoder::new(bytes);
        decoder.set_transformations(png::Transformations::EXPAND);
        let mut reader = decoder.read_info().unwrap();
        let color = reader.info().color_type;
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        (color, buf)
    }

    /// Both encodings give back the pixels: a palette for few colours, RGB for many.
    #[test]
    fn encoded_pngs_decode_to_the_same_pixels() {
        let (w, h) = (40u32, 30u32);
        let few: Vec<u8> = (0..w * h)
            .flat_map(|k| [(k % 7 * 30) as u8, (k / w % 5 * 50) as u8, 200])
            .collect();
        let many: Vec<u8> = (0..w * h)
            .flat_map(|k| [(k % 251) as u8, (k / 3 % 256) as u8, (k * 7 % 253) as u8])
            .collect();
        for (rgb, color) in [(few, png::ColorType::Indexed), (many, png::ColorType::Rgb)] {
            let (got_color, pixels) = decode(&encode_png(&rgb, (w, h)).unwrap());
            assert_eq!(got_color, color);
            assert_eq!(pixels, rgb);
        }
        assert!(encode_png(&[0; 5], (2, 1)).is_err());
    }
}
