//! Figures 3.1 to 3.4: the quartic's traced optimum and the LQR sensitivities.

use plotters::coord::Shift;
use plotters::prelude::*;
use sprl_viz::{DrawResult, FONT, Figure, series_color};

use super::{cross, normalise, viridis};
use crate::sensitivity::Quartic;

/// Figs. 3.1 and 3.2: `f(., c)` for three contexts, and `f` over `(theta, c)` with the
/// optimum curve, the naive warm start and the sensitivity predictor.
#[derive(Debug, Clone)]
pub struct QuarticFigure {
    /// `(c, theta_pred, theta*)` of the naive trace.
    pub naive: Vec<(f64, f64, f64)>,
    /// Where the naive corrector failed: `(c, start)`.
    pub naive_failure: Option<(f64, f64)>,
    /// `(c, theta_pred, theta*)` of the sensitivity trace.
    pub predictor: Vec<(f64, f64, f64)>,
}

fn zigzag(steps: &[(f64, f64, f64)]) -> Vec<(f64, f64)> {
    // The first context is solved from an arbitrary start: begin at its optimum.
    let mut path = Vec::new();
    for (i, &(c, pred, opt)) in steps.iter().enumerate() {
        if i > 0 {
            path.push((pred, c));
        }
        path.push((opt, c));
    }
    path
}

impl Figure for QuarticFigure {
    fn size(&self) -> (u32, u32) {
        (1400, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let panels = root.split_evenly((1, 2));
        let mut chart = ChartBuilder::on(&panels[0])
            .caption("f(theta, c) for c = 1, 0.7, 0.5", (FONT, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-5.0..5.0, -0.05..1.1)?;
        chart
            .configure_mesh()
            .x_desc("theta")
            .y_desc("f")
            .label_style((FONT, 13))
            .draw()?;
        for (i, c) in [1.0, 0.7, 0.5].into_iter().enumerate() {
            let centre = Quartic::optimum(c);
            let mut xs: Vec<f64> = (0..=2000)
                .map(|k| -5.0 + 10.0 * k as f64 / 2000.0)
                .collect();
            xs.extend((0..=2000).map(|k| centre - 0.04 + 0.08 * k as f64 / 2000.0));
            xs.sort_by(f64::total_cmp);
            let color = series_color(i);
            chart
                .draw_series(LineSeries::new(
                    xs.into_iter().map(|t| (t, Quartic::eval(t, c))),
                    color.stroke_width(2),
                ))?
                .label(format!("c = {c}"))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .draw()?;

        let mut chart = ChartBuilder::on(&panels[1])
            .caption(
                "tracing the optimum from c = 1 to c = 0.5 (dc = -0.01)",
                (FONT, 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-1.5..3.8, 0.5..1.0)?;
        chart
            .configure_mesh()
            .x_desc("theta")
            .y_desc("c")
            .label_style((FONT, 13))
            .draw()?;
        let (nt, nc) = (265, 50);
        let mut cells = Vec::new();
        for i in 0..nt {
            for j in 0..nc {
                let (t0, t1) = (
                    -1.5 + 5.3 * i as f64 / nt as f64,
                    -1.5 + 5.3 * (i + 1) as f64 / nt as f64,
                );
                let (c0, c1) = (
                    0.5 + 0.5 * j as f64 / nc as f64,
                    0.5 + 0.5 * (j + 1) as f64 / nc as f64,
                );
                let v = (0..8)
                    .map(|k| {
                        Quartic::eval(t0 + (t1 - t0) * (k as f64 + 0.5) / 8.0, 0.5 * (c0 + c1))
                    })
                    .fold(f64::INFINITY, f64::min);
                cells.push(Rectangle::new(
                    [(t0, c0), (t1, c1)],
                    viridis(0.15 + 0.8 * normalise(v, 0.0, 1.0)).filled(),
                ));
            }
        }
        chart.draw_series(cells)?;
        let (c_naive, c_pred) = (series_color(1), BLACK);
        let mut naive = zigzag(&self.naive);
        if let Some((c, start)) = self.naive_failure {
            naive.push((start, c));
        }
        chart
            .draw_series(LineSeries::new(naive, c_naive.stroke_width(2)))?
            .label(match self.naive_failure {
                Some((c, _)) => format!("naive warm start (fails at c = {c:.2})"),
                None => "naive warm start".to_string(),
            })
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c_naive.stroke_width(2)));
        if let Some((c, start)) = self.naive_failure {
            chart.draw_series([cross((start, c), 7, WHITE)])?;
        }
        chart
            .draw_series(LineSeries::new(
                zigzag(&self.predictor),
                c_pred.stroke_width(2),
            ))?
            .label("sensitivity predictor (3.2)")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c_pred.stroke_width(2)));
        let optimum: Vec<(f64, f64)> = (0..=200)
            .map(|k| {
                let c = 0.5 + 0.5 * k as f64 / 200.0;
                (Quartic::optimum(c), c)
            })
            .collect();
        chart
            .draw_series(DashedLineSeries::new(optimum, 6, 4, RED.stroke_width(2)))?
            .label("theta*(c) = (4 - 5c)^3")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], RED.stroke_width(2)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .draw()?;
        Ok(())
    }
}

/// Phase-plane bounds `(x range, xdot range)` covering `points`, padded by 10 %.
fn bounds<'a>(points: impl Iterator<Item = &'a (f64, f64)>) -> ((f64, f64), (f64, f64)) {
    let (mut x, mut v) = (
        (f64::INFINITY, f64::NEG_INFINITY),
        (f64::INFINITY, f64::NEG_INFINITY),
    );
    for &(a, b) in points {
        x = (x.0.min(a), x.1.max(a));
        v = (v.0.min(b), v.1.max(b));
    }
    let pad = |(lo, hi): (f64, f64)| {
        let m = 0.1 * (hi - lo).max(1.0);
        (lo - m, hi + m)
    };
    (pad(x), pad(v))
}

fn clip(points: &[(f64, f64)], (x, v): ((f64, f64), (f64, f64))) -> Vec<(f64, f64)> {
    points
        .iter()
        .map(|&(a, b)| (a.clamp(x.0, x.1), b.clamp(v.0, v.1)))
        .collect()
}

/// The trajectory the predicted actions for one goal produce.
#[derive(Debug, Clone)]
pub struct GoalTrajectory {
    /// The goal `(x, xdot)`.
    pub goal: (f64, f64),
    /// The states `(x, xdot)`.
    pub states: Vec<(f64, f64)>,
}

/// Fig. 3.3: uncontrolled flow, the optimal trajectory to `c_0 = [0 0]` and the
/// trajectories of the first-order predictions for other goals.
#[derive(Debug, Clone)]
pub struct LqrGoalsFigure {
    /// Uncontrolled trajectories `(x, xdot)`.
    pub uncontrolled: Vec<Vec<(f64, f64)>>,
    /// The optimal trajectory for `c_0`.
    pub optimal: Vec<(f64, f64)>,
    /// One trajectory of `a*(c_0) + grad a* (c - c_0)` per other goal.
    pub predicted: Vec<GoalTrajectory>,
    /// The largest deviation between predicted and re-solved actions.
    pub max_prediction_error: f64,
}

fn phase_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    (x, v): ((f64, f64), (f64, f64)),
) -> Result<
    ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    Box<dyn std::error::Error + Send + Sync>,
>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x.0..x.1, v.0..v.1)?;
    chart
        .configure_mesh()
        .x_desc("position x")
        .y_desc("velocity xdot")
        .label_style((FONT, 13))
        .draw()?;
    Ok(chart)
}

impl Figure for LqrGoalsFigure {
    fn size(&self) -> (u32, u32) {
        (800, 650)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let b = bounds(
            self.optimal.iter().chain(
                self.predicted
                    .iter()
                    .flat_map(|t| t.states.iter().chain([&t.goal])),
            ),
        );
        let mut chart = phase_chart(
            root,
            "LQR: optimum for c0 = [0 0] generalised by grad_c a*",
            b,
        )?;
        for traj in &self.uncontrolled {
            let inside: Vec<(f64, f64)> = traj
                .iter()
                .copied()
                .take_while(|&(x, v)| x >= b.0.0 && x <= b.0.1 && v >= b.1.0 && v <= b.1.1)
                .collect();
            chart.draw_series(LineSeries::new(inside, BLACK.mix(0.35).stroke_width(1)))?;
        }
        let blue = series_color(0);
        chart
            .draw_series(LineSeries::new(self.optimal.clone(), blue.stroke_width(3)))?
            .label("optimal actions for c0")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], blue.stroke_width(3)));
        for (i, traj) in self.predicted.iter().enumerate() {
            let s = chart.draw_series(DashedLineSeries::new(
                clip(&traj.states, b),
                8,
                5,
                blue.stroke_width(2),
            ))?;
            if i == 0 {
                s.label(format!(
                    "a*(c0) + grad_c a* (c - c0) (max error {:.1e})",
                    self.max_prediction_error
                ))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], blue.stroke_width(1))
                });
            }
        }
        chart.draw_series(self.predicted.iter().map(|t| cross(t.goal, 7, RED)))?;
        chart.draw_series([cross((0.0, 0.0), 7, RED)])?;
        if let Some(&s0) = self.optimal.first() {
            chart.draw_series([Circle::new(s0, 5, BLACK.filled())])?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .draw()?;
        Ok(())
    }
}

/// Fig. 3.4: a noisy run of the open-loop plan against the model-predictive correction.
#[derive(Debug, Clone)]
pub struct LqrMpcFigure {
    /// Open-loop trajectory.
    pub open_loop: Vec<(f64, f64)>,
    /// MPC trajectory.
    pub mpc: Vec<(f64, f64)>,
    /// The goal.
    pub goal: (f64, f64),
    /// The noise standard deviation.
    pub sigma: f64,
}

impl Figure for LqrMpcFigure {
    fn size(&self) -> (u32, u32) {
        (800, 650)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let b = bounds(
            self.mpc
                .iter()
                .chain([&self.goal])
                .chain(self.open_loop.iter().take(self.open_loop.len() * 2 / 3)),
        );
        let mut chart = phase_chart(
            root,
            &format!("perturbed LQR (sigma = {}): open loop vs MPC", self.sigma),
            b,
        )?;
        let (blue, orange) = (series_color(0), series_color(1));
        chart
            .draw_series(LineSeries::new(
                clip(&self.open_loop, b),
                blue.stroke_width(3),
            ))?
            .label("open-loop a*([s0 sg])")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], blue.stroke_width(3)));
        chart
            .draw_series(DashedLineSeries::new(
                clip(&self.mpc, b),
                8,
                5,
                orange.stroke_width(3),
            ))?
            .label("corrected by grad_s0 a* every step")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], orange.stroke_width(3)));
        chart.draw_series([cross(self.goal, 8, RED)])?;
        if let Some(&s0) = self.open_loop.first() {
            chart.draw_series([Circle::new(s0, 5, BLACK.filled())])?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .draw()?;
        Ok(())
    }
}
