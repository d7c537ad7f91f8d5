//! # sprl-viz
//!
//! One place that turns a drawing into figure files: every figure of the experiments
//! (`sprl experiment`, `sprl plot`) and of the analyses (`sprl analyze`) is written as both
//! PNG and SVG from the same [`Figure::draw`] code, with the same embedded font (DejaVu Sans,
//! so no system fonts are needed) and the same palette.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

/// The font family name every figure uses; registered from the embedded TTF.
pub const FONT: &str = "sans-serif";

static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: OnceLock<Result<(), String>> = OnceLock::new();

/// The series palette: colour-blind-safe (Okabe-Ito), in the order series are drawn.
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(240, 228, 66),
    RGBColor(0, 0, 0),
];

/// The colour of series `i` (wrapping around the palette).
pub fn series_color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// The error a drawing or a figure file reports.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    /// Drawing on a backend failed.
    #[error("drawing {path} failed: {message}")]
    Draw {
        /// The file being drawn.
        path: PathBuf,
        /// The backend's message.
        message: String,
    },
    /// The output directory could not be created.
    #[error("cannot create {path}: {source}")]
    Io {
        /// The directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// The result a [`Figure::draw`] returns; any backend error converts into it with `?`.
pub type DrawResult = Result<(), Box<dyn std::error::Error + Send + Sync>>;

/// Something that can be drawn onto any plotters backend.
pub trait Figure {
    /// Size in pixels (width, height) of the PNG; the SVG uses the same units.
    fn size(&self) -> (u32, u32) {
        (900, 600)
    }
    /// Draws the figure onto `root`, which is already filled white.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static;
}

/// Registers the embedded font once; the outcome of the first attempt is kept.
fn register_font() -> Result<(), VizError> {
    REGISTER
        .get_or_init(|| {
            plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES)
                .map_err(|_| "the embedded DejaVu Sans font is not a valid TTF".to_string())
        })
        .clone()
        .map_err(|message| VizError::Draw {
            path: PathBuf::from("assets/DejaVuSans.ttf"),
            message,
        })
}

/// Writes `figure` to `<stem>.png` and `<stem>.svg`, creating the parent directory, and
/// returns both paths.
pub fn save(figure: &impl Figure, stem: &Path) -> Result<[PathBuf; 2], VizError> {
    register_font()?;
    if let Some(dir) = stem.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| VizError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    let size = figure.size();
    let draw_err = |path: &Path, e: &dyn std::fmt::Display| VizError::Draw {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    {
        let root = BitMapBackend::new(&png, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(&png, &e))?;
        figure.draw(&root).map_err(|e| draw_err(&png, &e))?;
        root.present().map_err(|e| draw_err(&png, &e))?;
    }
    {
        let root = SVGBackend::new(&svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(&svg, &e))?;
        figure.draw(&root).map_err(|e| draw_err(&svg, &e))?;
        root.present().map_err(|e| draw_err(&svg, &e))?;
    }
    Ok([png, svg])
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Line;
    impl Figure for Line {
        fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
        where
            DB::ErrorType: 'static,
        {
            let mut chart = ChartBuilder::on(root)
                .caption("test", (FONT, 20))
                .x_label_area_size(30)
                .y_label_area_size(30)
                .build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
            chart.configure_mesh().draw()?;
            chart.draw_series(LineSeries::new([(0.0, 0.0), (1.0, 1.0)], series_color(0)))?;
            Ok(())
        }
    }

    #[test]
    fn writes_png_and_svg() {
        let dir = std::env::temp_dir().join(format!("sprl-viz-{}", std::process::id()));
        let [png, svg] = save(&Line, &dir.join("line")).expect("figure saved");
        let png_bytes = std::fs::read(&png).expect("png exists");
        assert_eq!(&png_bytes[..8], b"\x89PNG\r\n\x1a\n");
        let svg_text = std::fs::read_to_string(&svg).expect("svg exists");
        assert!(svg_text.contains("<svg") && svg_text.contains("<polyline"));
        std::fs::remove_dir_all(dir).ok();
    }
}
