//! Figures 2.1 to 2.3: the homotopy of section 2 and the predator-prey equilibria.

use plotters::coord::Shift;
use plotters::prelude::*;
use sprl_viz::{DrawResult, FONT, Figure, series_color};

use super::{colorbar, cross, normalise, viridis};
use crate::continuation::ThesisHomotopy;

/// Figs. 2.1 and 2.2: `f, g, h` with plain-Newton success rates; `H` over `(x, lambda)` with
/// its root curves and the naive and tangent predictor-corrector paths; the same paths in
/// the bump coordinate `z = (x - c) 10^c`, where the bump is the fixed band `|z| <= 1`.
#[derive(Debug, Clone)]
pub struct HomotopyFigure {
    /// f, g and h.
    pub functions: Vec<FunctionCurve>,
    /// Algorithm 1: corrected points `(x, lambda)`.
    pub predictor_corrected: Vec<(f64, f64)>,
    /// Algorithm 1: predicted points `(x, lambda)`.
    pub predictor_predicted: Vec<(f64, f64)>,
    /// Naive scheme: corrected points.
    pub naive_corrected: Vec<(f64, f64)>,
    /// Naive scheme: predicted points (the previous root at the next lambda).
    pub naive_predicted: Vec<(f64, f64)>,
    /// The lambda at which the naive corrector failed.
    pub naive_failure: Option<f64>,
}

/// One function of fig. 2.1 with its plain-Newton success rate.
#[derive(Debug, Clone)]
pub struct FunctionCurve {
    /// The legend label.
    pub label: String,
    /// Samples `(x, H(x, lambda))`.
    pub samples: Vec<(f64, f64)>,
    /// The fraction of starting points from which Newton (2.1) converged.
    pub newton_success: f64,
}

fn zigzag(corrected: &[(f64, f64)], predicted: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut path = Vec::new();
    for (i, c) in corrected.iter().enumerate() {
        path.push(*c);
        if let Some(p) = predicted.get(i) {
            path.push(*p);
        }
    }
    path
}

fn bump_z(x: f64, lambda: f64) -> f64 {
    let c = ThesisHomotopy::centre(lambda);
    ((x - c) * 10f64.powf(c)).clamp(-3.0, 3.0)
}

impl Figure for HomotopyFigure {
    fn size(&self) -> (u32, u32) {
        (1650, 560)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let panels = root.split_evenly((1, 3));
        // (a) f, g, h.
        let mut chart = ChartBuilder::on(&panels[0])
            .caption("f = H(., 1), g = H(., 0.75), h = H(., 0)", (FONT, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-2.5..4.5, -1.05..0.4)?;
        chart
            .configure_mesh()
            .x_desc("x")
            .y_desc("H(x, lambda)")
            .label_style((FONT, 13))
            .draw()?;
        for (
            i,
            FunctionCurve {
                label,
                samples,
                newton_success: success,
            },
        ) in self.functions.iter().enumerate()
        {
            let color = series_color(i);
            chart
                .draw_series(LineSeries::new(
                    samples.iter().copied(),
                    color.stroke_width(2),
                ))?
                .label(format!(
                    "{label}: Newton converges from {:.1} %",
                    100.0 * success
                ))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], color.stroke_width(2))
                });
        }
        chart.draw_series(DashedLineSeries::new(
            [(-2.5, 0.0), (4.5, 0.0)],
            6,
            4,
            RED.stroke_width(1),
        ))?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .draw()?;

        // (b) H over (x, lambda).
        let mut chart = ChartBuilder::on(&panels[1])
            .caption("H(x, lambda), root curves, naive vs predictor", (FONT, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-2.5..4.5, 0.0..1.0)?;
        chart
            .configure_mesh()
            .x_desc("x")
            .y_desc("lambda")
            .label_style((FONT, 13))
            .draw()?;
        let (nx, nl) = (280, 100);
        let mut cells = Vec::with_capacity(nx * nl);
        for i in 0..nx {
            for j in 0..nl {
                let (x0, x1) = (
                    -2.5 + 7.0 * i as f64 / nx as f64,
                    -2.5 + 7.0 * (i + 1) as f64 / nx as f64,
                );
                let (l0, l1) = (j as f64 / nl as f64, (j + 1) as f64 / nl as f64);
                // The maximum over a few samples keeps the narrow bump visible.
                let v = (0..8)
                    .map(|k| {
                        ThesisHomotopy::eval(
                            x0 + (x1 - x0) * (k as f64 + 0.5) / 8.0,
                            0.5 * (l0 + l1),
                        )
                    })
                    .fold(f64::NEG_INFINITY, f64::max);
                let color = if v < 0.0 {
                    viridis(0.15 + 0.35 * normalise(v, -63.0 / 64.0, 0.0))
                } else {
                    viridis(0.95)
                };
                cells.push(Rectangle::new([(x0, l0), (x1, l1)], color.filled()));
            }
        }
        chart.draw_series(cells)?;
        for side in 0..2 {
            let curve: Vec<(f64, f64)> = (0..=400)
                .map(|k| {
                    let l = k as f64 / 400.0;
                    (ThesisHomotopy::roots(l)[side], l)
                })
                .collect();
            let series =
                chart.draw_series(DashedLineSeries::new(curve, 6, 4, RED.stroke_width(2)))?;
            if side == 0 {
                series
                    .label("roots of H")
                    .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], RED.stroke_width(2)));
            }
        }
        let naive = zigzag(&self.naive_corrected, &self.naive_predicted);
        let (c_naive, c_pred) = (series_color(1), WHITE);
        chart
            .draw_series(LineSeries::new(naive, c_naive.stroke_width(2)))?
            .label(match self.naive_failure {
                Some(l) => format!("naive (fails at lambda = {l:.2})"),
                None => "naive".to_string(),
            })
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c_naive.stroke_width(2)));
        let pred = zigzag(&self.predictor_corrected, &self.predictor_predicted);
        chart
            .draw_series(LineSeries::new(pred, c_pred.stroke_width(2)))?
            .label("predictor (Algorithm 1)")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], c_pred.stroke_width(2)));
        if let (Some(l), Some(&(x, _))) = (self.naive_failure, self.naive_predicted.last()) {
            chart.draw_series([cross((x, l), 7, BLACK)])?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(RGBColor(150, 150, 150).mix(0.9))
            .border_style(BLACK)
            .label_font((FONT, 13))
            .draw()?;

        // (c) the bump coordinate.
        let mut chart = ChartBuilder::on(&panels[2])
            .caption(
                "bump coordinate z = (x - c) 10^c (|z| <= 1: H' != 0)",
                (FONT, 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-3.0..3.0, 0.0..1.0)?;
        chart
            .configure_mesh()
            .x_desc("z (clamped to [-3, 3])")
            .y_desc("lambda")
            .label_style((FONT, 13))
            .draw()?;
        chart.draw_series([Rectangle::new(
            [(-1.0, 0.0), (1.0, 1.0)],
            viridis(0.9).mix(0.35).filled(),
        )])?;
        let zr = ThesisHomotopy::root_offset();
        for z in [-zr, zr] {
            chart.draw_series(DashedLineSeries::new(
                [(z, 0.0), (z, 1.0)],
                6,
                4,
                RED.stroke_width(2),
            ))?;
        }
        let to_z = |pts: &[(f64, f64)]| {
            pts.iter()
                .map(|&(x, l)| (bump_z(x, l), l))
                .collect::<Vec<_>>()
        };
        let naive = zigzag(&to_z(&self.naive_corrected), &to_z(&self.naive_predicted));
        chart.draw_series(LineSeries::new(naive.clone(), c_naive.stroke_width(2)))?;
        chart.draw_series(naive.iter().map(|&p| Circle::new(p, 2, c_naive.filled())))?;
        let pred = zigzag(
            &to_z(&self.predictor_corrected),
            &to_z(&self.predictor_predicted),
        );
        let c_pred = BLACK;
        chart.draw_series(LineSeries::new(pred.clone(), c_pred.stroke_width(2)))?;
        chart.draw_series(pred.iter().map(|&p| Circle::new(p, 2, c_pred.filled())))?;
        Ok(())
    }
}

/// Fig. 2.3: the traced equilibria of (2.6) over `(lambda, x0)` coloured by `x1`, and over
/// `(x0, x1)` coloured by `lambda`.
#[derive(Debug, Clone)]
pub struct PredatorPreyFigure {
    /// One traced curve per starting root: `(label, points [x0 x1 lambda])`.
    pub curves: Vec<(String, Vec<[f64; 3]>)>,
    /// Detected crossings (bifurcations) `[x0 x1 lambda]`.
    pub crossings: Vec<[f64; 3]>,
}

impl Figure for PredatorPreyFigure {
    fn size(&self) -> (u32, u32) {
        (1500, 600)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let (plots, bars) = root.split_horizontally(1300);
        let panels = plots.split_evenly((1, 2));
        let bar_areas = bars.split_evenly((1, 2));
        let all = || self.curves.iter().flat_map(|(_, c)| c.iter());
        let (x1_lo, x1_hi) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p[1]), b.max(p[1]))
        });
        let mut left = ChartBuilder::on(&panels[0])
            .caption("equilibria x0 over lambda (colour: x1)", (FONT, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..1.0, -1.6..1.6)?;
        left.configure_mesh()
            .x_desc("homotopy lambda (model lambda = 1 - this)")
            .y_desc("x0")
            .label_style((FONT, 13))
            .draw()?;
        let mut right = ChartBuilder::on(&panels[1])
            .caption("equilibria x1 over x0 (colour: lambda)", (FONT, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(-1.6..1.6, -0.6..2.2)?;
        right
            .configure_mesh()
            .x_desc("x0")
            .y_desc("x1")
            .label_style((FONT, 13))
            .draw()?;
        for (label, curve) in &self.curves {
            for pair in curve.windows(2) {
                let (a, b) = (pair[0], pair[1]);
                let c1 = viridis(normalise(0.5 * (a[1] + b[1]), x1_lo, x1_hi));
                left.draw_series(LineSeries::new(
                    [(a[2], a[0]), (b[2], b[0])],
                    c1.stroke_width(3),
                ))?;
                let c2 = viridis(0.5 * (a[2] + b[2]));
                right.draw_series(LineSeries::new(
                    [(a[0], a[1]), (b[0], b[1])],
                    c2.stroke_width(3),
                ))?;
            }
            if let Some(start) = curve.first() {
                left.draw_series([Circle::new((start[2], start[0]), 5, BLACK.filled())])?;
                right.draw_series([Circle::new((start[0], start[1]), 5, BLACK.filled())])?;
                left.draw_series([Text::new(
                    label.clone(),
                    (start[2] - 0.2, start[0] + 0.08),
                    (FONT, 13),
                )])?;
            }
        }
        for p in &self.crossings {
            left.draw_series([cross((p[2], p[0]), 7, RED)])?;
            left.draw_series([Text::new(
                format!("{:.3}", p[2]),
                (p[2] + 0.01, p[0] - 0.08),
                (FONT, 13).into_font().color(&RED),
            )])?;
            right.draw_series([cross((p[0], p[1]), 7, RED)])?;
        }
        left.draw_series(DashedLineSeries::new(
            [(0.0, 0.0), (1.0, 0.0)],
            5,
            4,
            BLACK.mix(0.4).stroke_width(1),
        ))?;
        right.draw_series(DashedLineSeries::new(
            [(-1.6, 0.0), (1.6, 0.0)],
            5,
            4,
            BLACK.mix(0.4).stroke_width(1),
        ))?;
        right.draw_series(DashedLineSeries::new(
            [(0.0, -0.6), (0.0, 2.2)],
            5,
            4,
            BLACK.mix(0.4).stroke_width(1),
        ))?;
        colorbar(&bar_areas[0], x1_lo, x1_hi, "x1")?;
        colorbar(&bar_areas[1], 0.0, 1.0, "lambda")?;
        Ok(())
    }
}
