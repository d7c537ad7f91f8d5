//! Figures 3.5 to 3.8: grid worlds, the metric matrices and the context path.

use plotters::coord::Shift;
use plotters::prelude::*;
use sprl_viz::{DrawResult, FONT, Figure, series_color};

use super::{colorbar, normalise, viridis};
use crate::mdp::GridWorld;

/// The plotting position of the centre of the grid cell of state `s` (`y = 0` on top).
fn centre(s: usize) -> (f64, f64) {
    let [x, y] = GridWorld::position(s);
    (x as f64 + 0.5, 3.5 - y as f64)
}

fn height_color(h: u8) -> RGBColor {
    let base = viridis(0.25 + 0.7 * f64::from(h) / 3.0);
    RGBColor(
        ((u16::from(base.0) + 2 * 255) / 3) as u8,
        ((u16::from(base.1) + 2 * 255) / 3) as u8,
        ((u16::from(base.2) + 2 * 255) / 3) as u8,
    )
}

type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

fn draw_world<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    world: &GridWorld,
) -> Result<Chart<'a, DB>, Box<dyn std::error::Error + Send + Sync>>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 16))
        .margin(10)
        .build_cartesian_2d(0.0..4.0, 0.0..4.0)?;
    for s in 0..GridWorld::N_STATES {
        let (cx, cy) = centre(s);
        let h = world.height(s);
        chart.draw_series([
            Rectangle::new(
                [(cx - 0.5, cy - 0.5), (cx + 0.5, cy + 0.5)],
                height_color(h).filled(),
            ),
            Rectangle::new([(cx - 0.5, cy - 0.5), (cx + 0.5, cy + 0.5)], BLACK.mix(0.3)),
        ])?;
        let [x, y] = GridWorld::position(s);
        chart.draw_series([Text::new(
            format!("[{x} {y}] h{h}"),
            (cx - 0.45, cy + 0.42),
            (FONT, 11).into_font().color(&BLACK.mix(0.6)),
        )])?;
    }
    Ok(chart)
}

fn arrow<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    from: (f64, f64),
    to: (f64, f64),
    color: RGBColor,
    width: u32,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let len = (dx * dx + dy * dy).sqrt().max(1e-9);
    let (ux, uy) = (dx / len, dy / len);
    let tip = (to.0 - ux * 0.2, to.1 - uy * 0.2);
    let start = (from.0 + ux * 0.15, from.1 + uy * 0.15);
    chart.draw_series([PathElement::new([start, tip], color.stroke_width(width))])?;
    let back = (tip.0 - ux * 0.12, tip.1 - uy * 0.12);
    let (px, py) = (-uy * 0.07, ux * 0.07);
    chart.draw_series([Polygon::new(
        [tip, (back.0 + px, back.1 + py), (back.0 - px, back.1 - py)],
        color.filled(),
    )])?;
    Ok(())
}

/// Fig. 3.5: grid worlds with a start, a goal and the optimal path.
#[derive(Debug, Clone)]
pub struct GridWorldsFigure {
    /// The world.
    pub world: GridWorld,
    /// `(goal state, start state, visited states)` per panel.
    pub panels: Vec<(usize, usize, Vec<usize>)>,
}

impl Figure for GridWorldsFigure {
    fn size(&self) -> (u32, u32) {
        (420 * self.panels.len() as u32, 460)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let areas = root.split_evenly((1, self.panels.len()));
        for (area, (goal, start, path)) in areas.iter().zip(&self.panels) {
            let [gx, gy] = GridWorld::position(*goal);
            let mut chart = draw_world(
                area,
                &format!("goal [{gx} {gy}]: optimal path"),
                &self.world,
            )?;
            for pair in path.windows(2) {
                if pair[0] != pair[1] {
                    arrow(
                        &mut chart,
                        centre(pair[0]),
                        centre(pair[1]),
                        series_color(0),
                        3,
                    )?;
                }
            }
            chart.draw_series([Circle::new(centre(*start), 9, series_color(0).filled())])?;
            chart.draw_series([Circle::new(centre(*goal), 9, RED.filled())])?;
        }
        Ok(())
    }
}

/// Figs. 3.6 and 3.7: `d_B` and `d_LB` between all states of the flat grid world.
#[derive(Debug, Clone)]
pub struct MetricsFigure {
    /// `(title, 16 x 16 distances)`.
    pub metrics: Vec<(String, Vec<Vec<f64>>)>,
    /// Pairs to outline (e.g. the mirrored states).
    pub highlight: Vec<(usize, usize)>,
}

impl Figure for MetricsFigure {
    fn size(&self) -> (u32, u32) {
        (620 * self.metrics.len() as u32 + 110, 640)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let (plots, bar) = root.split_horizontally(620 * self.metrics.len() as u32);
        let areas = plots.split_evenly((1, self.metrics.len()));
        let hi = self
            .metrics
            .iter()
            .flat_map(|(_, m)| m.iter().flatten())
            .copied()
            .fold(0.0, f64::max);
        let label = |v: &SegmentValue<i32>| match v {
            SegmentValue::CenterOf(i) | SegmentValue::Exact(i) if (0..16).contains(i) => {
                let [x, y] = GridWorld::position(*i as usize);
                format!("{x}{y}")
            }
            _ => String::new(),
        };
        for (area, (title, m)) in areas.iter().zip(&self.metrics) {
            let mut chart = ChartBuilder::on(area)
                .caption(title, (FONT, 18))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(45)
                .build_cartesian_2d((0..16).into_segmented(), (0..16).into_segmented())?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_labels(16)
                .y_labels(16)
                .x_label_formatter(&label)
                .y_label_formatter(&label)
                .x_desc("s2 as [x y] digits")
                .y_desc("s1 as [x y] digits")
                .label_style((FONT, 11))
                .draw()?;
            let mut cells = Vec::new();
            for (i, row) in m.iter().enumerate() {
                for (j, &v) in row.iter().enumerate() {
                    let (i, j) = (i as i32, j as i32);
                    cells.push(Rectangle::new(
                        [
                            (SegmentValue::Exact(j), SegmentValue::Exact(i)),
                            (SegmentValue::Exact(j + 1), SegmentValue::Exact(i + 1)),
                        ],
                        viridis(normalise(v, 0.0, hi)).filled(),
                    ));
                }
            }
            chart.draw_series(cells)?;
            for &(a, b) in &self.highlight {
                for (r, c) in [(a, b), (b, a)] {
                    let (r, c) = (r as i32, c as i32);
                    chart.draw_series([Rectangle::new(
                        [
                            (SegmentValue::Exact(c), SegmentValue::Exact(r)),
                            (SegmentValue::Exact(c + 1), SegmentValue::Exact(r + 1)),
                        ],
                        RED.stroke_width(3),
                    )])?;
                }
            }
        }
        colorbar(&bar, 0.0, hi, "distance")?;
        Ok(())
    }
}

/// Fig. 3.8: context graph edges weighted by a distance between MDPs, the shortest path
/// under it and the linear interpolation.
#[derive(Debug, Clone)]
pub struct ContextPathFigure {
    /// The world.
    pub world: GridWorld,
    /// The agent's start state.
    pub start: usize,
    /// One panel per measure.
    pub panels: Vec<ContextPanel>,
}

/// One measure's panel of [`ContextPathFigure`].
#[derive(Debug, Clone)]
pub struct ContextPanel {
    /// The caption.
    pub title: String,
    /// `(context i, context j, cost)` of the pruned graph's edges.
    pub edges: Vec<(usize, usize, f64)>,
    /// The shortest path.
    pub path: Vec<usize>,
    /// The linear interpolation.
    pub linear: Vec<usize>,
}

impl Figure for ContextPathFigure {
    fn size(&self) -> (u32, u32) {
        (560 * self.panels.len() as u32, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let areas = root.split_evenly((1, self.panels.len()));
        for (
            area,
            ContextPanel {
                title,
                edges,
                path,
                linear,
            },
        ) in areas.iter().zip(&self.panels)
        {
            let mut chart = draw_world(area, title, &self.world)?;
            let hi = edges.iter().map(|e| e.2).fold(0.0, f64::max);
            for &(i, j, w) in edges {
                let (a, b) = (centre(i), centre(j));
                chart.draw_series([PathElement::new(
                    [a, b],
                    viridis(normalise(w, 0.0, hi)).stroke_width(4),
                )])?;
                let mid = (0.5 * (a.0 + b.0) - 0.12, 0.5 * (a.1 + b.1) + 0.06);
                chart.draw_series([Text::new(format!("{w:.2}"), mid, (FONT, 11))])?;
            }
            let lin: Vec<(f64, f64)> = linear
                .iter()
                .map(|&s| (centre(s).0, centre(s).1 - 0.08))
                .collect();
            chart.draw_series(DashedLineSeries::new(lin, 6, 4, BLACK.stroke_width(2)))?;
            for pair in path.windows(2) {
                arrow(&mut chart, centre(pair[0]), centre(pair[1]), RED, 3)?;
            }
            if let (Some(&a), Some(&b)) = (path.first(), path.last()) {
                chart.draw_series([
                    Circle::new(centre(a), 8, RED.filled()),
                    Circle::new(centre(b), 8, RED.filled()),
                ])?;
            }
            let (sx, sy) = centre(self.start);
            chart.draw_series([Circle::new(
                (sx + 0.25, sy - 0.25),
                7,
                series_color(0).filled(),
            )])?;
        }
        Ok(())
    }
}
