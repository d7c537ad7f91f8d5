//! The figures of the studies, drawn through [`sprl_viz::Figure`] so that every one is
//! written as PNG and SVG with the shared font and palette.

mod bisimulation;
mod continuation;
mod sensitivity;

pub use bisimulation::{ContextPanel, ContextPathFigure, GridWorldsFigure, MetricsFigure};
pub use continuation::{FunctionCurve, HomotopyFigure, PredatorPreyFigure};
pub use sensitivity::{GoalTrajectory, LqrGoalsFigure, LqrMpcFigure, QuarticFigure};

use plotters::coord::Shift;
use plotters::prelude::*;
use sprl_viz::{DrawResult, FONT};

/// Viridis anchors (matplotlib), interpolated linearly.
const VIRIDIS: [(u8, u8, u8); 9] = [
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

/// The viridis colour of `t` in `[0, 1]` (clamped).
pub fn viridis(t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (VIRIDIS.len() - 1) as f64;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mix = |p: u8, q: u8| (f64::from(p) + f * (f64::from(q) - f64::from(p))).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// `(value - lo) / (hi - lo)`, or 0.5 for an empty range.
pub fn normalise(value: f64, lo: f64, hi: f64) -> f64 {
    if hi > lo {
        (value - lo) / (hi - lo)
    } else {
        0.5
    }
}

/// A vertical colour bar for `[lo, hi]` with a label, drawn into `area`.
pub fn colorbar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lo: f64,
    hi: f64,
    label: &str,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (lo, hi) = if hi > lo {
        (lo, hi)
    } else {
        (lo - 0.5, lo + 0.5)
    };
    let mut chart = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(50)
        .margin_right(10)
        .y_label_area_size(55)
        .caption(label, (FONT, 14))
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_y_mesh()
        .disable_x_axis()
        .y_labels(6)
        .label_style((FONT, 12))
        .draw()?;
    let n = 100;
    chart.draw_series((0..n).map(|i| {
        let a = lo + (hi - lo) * i as f64 / n as f64;
        let b = lo + (hi - lo) * (i + 1) as f64 / n as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            viridis(normalise(0.5 * (a + b), lo, hi)).filled(),
        )
    }))?;
    Ok(())
}

/// A red cross marker of the given pixel size.
pub fn cross<C>(at: C, size: i32, color: RGBColor) -> Cross<C, i32> {
    Cross::new(at, size, color.stroke_width(2))
}
