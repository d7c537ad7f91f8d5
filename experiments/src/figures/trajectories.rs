//! Trajectories of final policies drawn into the environment (thesis figs. 5.3, 5.7): panels
//! in a grid (one row per algorithm), each the scene of a context below and trajectories in
//! the algorithm's colour above.

use plotters::coord::Shift;
use plotters::prelude::*;
use sprl_core::env::Point;
use sprl_viz::{DrawResult, FONT, Figure, series_color};

use super::scene::{Scene, Shape};

/// One algorithm's panel.
#[derive(Debug, Clone)]
pub struct TrajectoryPanel {
    /// Panel title (algorithm, seed, success count).
    pub title: String,
    /// The environment drawn below.
    pub scene: Scene,
    /// Visited positions per episode, in the environment's world frame.
    pub paths: Vec<Vec<Point>>,
    /// Whether each episode succeeded (failed ones are drawn thinner and fainter).
    pub success: Vec<bool>,
    /// Colour index ([`series_color`]) of the trajectories: the algorithm's.
    pub series: usize,
}

/// The figure: panels side by side.
#[derive(Debug, Clone)]
pub struct Trajectories {
    /// Figure title.
    pub title: String,
    /// The panels, row by row.
    pub panels: Vec<TrajectoryPanel>,
    /// Panels per row.
    pub columns: usize,
}

impl Trajectories {
    fn grid(&self) -> (usize, usize) {
        let cols = self.columns.clamp(1, self.panels.len().max(1));
        (self.panels.len().div_ceil(cols).max(1), cols)
    }
}

impl Figure for Trajectories {
    fn size(&self) -> (u32, u32) {
        let (rows, cols) = self.grid();
        (480 * cols as u32, 40 + 440 * rows as u32)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let root = root.titled(&self.title, (FONT, 20))?;
        let areas = root.split_evenly(self.grid());
        for (panel, area) in self.panels.iter().zip(&areas) {
            draw_panel(panel, series_color(panel.series), area)?;
        }
        Ok(())
    }
}

fn draw_shape<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    shape: &Shape,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    match shape {
        Shape::Line {
            points,
            color,
            width,
        } => {
            chart.draw_series(LineSeries::new(points.clone(), color.stroke_width(*width)))?;
        }
        Shape::Filled { points, color } => {
            chart.draw_series(std::iter::once(Polygon::new(
                points.clone(),
                color.filled(),
            )))?;
        }
        Shape::Dot { at, color, radius } => {
            chart.draw_series(std::iter::once(Circle::new(*at, *radius, color.filled())))?;
        }
        Shape::Cross { at, color, size } => {
            chart.draw_series(std::iter::once(Cross::new(
                *at,
                *size,
                color.stroke_width(3),
            )))?;
        }
    }
    Ok(())
}

/// The scene's ranges widened to hold the trajectories (with a small margin), but by at
/// most the scene's own width on each side, so a diverging episode cannot shrink the scene
/// to a dot; points beyond are clamped to the border.
pub fn fit_ranges(panel: &TrajectoryPanel) -> ((f64, f64), (f64, f64)) {
    let s = &panel.scene;
    let fit = |r: (f64, f64), coord: &dyn Fn((f64, f64)) -> f64| {
        let w = r.1 - r.0;
        let pts = panel.paths.iter().flatten().map(|p| coord((s.project)(*p)));
        let (lo, hi) = pts
            .filter(|v| v.is_finite())
            .fold((r.0, r.1), |(lo, hi), v| {
                (lo.min(v - 0.03 * w), hi.max(v + 0.03 * w))
            });
        (lo.max(r.0 - w), hi.min(r.1 + w))
    };
    (fit(s.x_range, &|p| p.0), fit(s.y_range, &|p| p.1))
}

fn draw_panel<DB: DrawingBackend>(
    panel: &TrajectoryPanel,
    color: RGBColor,
    area: &DrawingArea<DB, Shift>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let s = &panel.scene;
    let (xr, yr) = fit_ranges(panel);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT, 16))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE.mix(0.0))
        .x_desc(s.x_label.as_str())
        .y_desc(s.y_label.as_str())
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .draw()?;
    for shape in &s.background {
        draw_shape(&mut chart, shape)?;
    }
    for (path, ok) in panel.paths.iter().zip(&panel.success) {
        // Points outside the plot are clamped to its border so lines do not spill over.
        let pts: Vec<(f64, f64)> = path
            .iter()
            .map(|p| {
                let (x, y) = (s.project)(*p);
                (x.clamp(xr.0, xr.1), y.clamp(yr.0, yr.1))
            })
            .collect();
        let style = if *ok {
            color.mix(0.8).stroke_width(2)
        } else {
            color.mix(0.5).stroke_width(1)
        };
        chart.draw_series(LineSeries::new(pts, style))?;
    }
    for shape in &s.foreground {
        draw_shape(&mut chart, shape)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figures::gate::GateDrawer;
    use crate::figures::scene::SceneDrawer;
    use crate::figures::{hex, svg_check};

    #[test]
    fn one_polyline_per_episode_in_the_panel_colour() {
        let drawer = GateDrawer::default();
        let path = |x_gate: f64| -> Vec<Point> {
            (0..=20)
                .map(|k| {
                    let t = k as f64 / 20.0;
                    let y = 5.0 * (1.0 - t);
                    let x = if y > 2.5 {
                        x_gate * (5.0 - y) / 2.5
                    } else {
                        x_gate * y / 2.5
                    };
                    [x, y, 0.0]
                })
                .collect()
        };
        let panels = vec![
            TrajectoryPanel {
                title: "sprl".into(),
                scene: drawer.scene(&[-4.0, 0.2]),
                paths: vec![path(-4.0), path(-3.9), path(-4.1)],
                success: vec![true, true, false],
                series: 0,
            },
            TrajectoryPanel {
                title: "creps".into(),
                scene: drawer.scene(&[-4.0, 0.2]),
                paths: vec![path(0.0), path(0.5)],
                success: vec![false, false],
                series: 1,
            },
        ];
        let fig = Trajectories {
            title: "trajectories".into(),
            panels,
            columns: 2,
        };
        let dir = std::env::temp_dir().join(format!("sprl-exp-traj-{}", std::process::id()));
        let [png, svg] = sprl_viz::save(&fig, &dir.join("traj")).expect("saved");
        assert_eq!(svg_check::png_size(&png), fig.size());
        let text = svg_check::svg_text(&svg);
        let lines = svg_check::count_by_attr(&text, "polyline", "stroke");
        assert_eq!(lines.get(&hex(series_color(0))), Some(&3), "{lines:?}");
        assert_eq!(lines.get(&hex(series_color(1))), Some(&2), "{lines:?}");
        // Two wall segments per panel.
        assert_eq!(lines.get("#5A5A5A"), Some(&4), "{lines:?}");
        std::fs::remove_dir_all(dir).ok();
    }
}
