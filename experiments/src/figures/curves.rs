//! Learning curves: the median across seeds as a thick line and the 10-90 % quantile
//! interval as a shaded band, one colour per algorithm, one panel per metric
//! (thesis figs. 5.2, 5.4, 5.6, left).

use plotters::coord::Shift;
use plotters::prelude::*;
use sprl_viz::{DrawResult, FONT, Figure, series_color};

use super::padded;
use crate::summary::{AlgorithmSummary, SUMMARISED};

/// One curve: `(iteration, q10, q50, q90)` points.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Legend label (the algorithm).
    pub label: String,
    /// Points in iteration order.
    pub points: Vec<(f64, [f64; 3])>,
}

/// One panel: a metric over iterations.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Y axis label.
    pub y_label: String,
    /// Fixed y range, or `None` to fit the data.
    pub y_range: Option<(f64, f64)>,
    /// One curve per algorithm; curve `i` is drawn in [`series_color`]`(i)`.
    pub curves: Vec<Curve>,
}

/// Panels side by side under one title.
#[derive(Debug, Clone, PartialEq)]
pub struct LearningCurves {
    /// Figure title.
    pub title: String,
    /// The panels, left to right.
    pub panels: Vec<Panel>,
}

impl LearningCurves {
    /// Target success and target reward per algorithm (fig. 5.2, left).
    pub fn from_summary(title: &str, algorithms: &[AlgorithmSummary]) -> LearningCurves {
        LearningCurves {
            title: title.to_string(),
            panels: vec![
                panel(
                    algorithms,
                    "eval_success",
                    "success rate on target contexts",
                    Some((0.0, 1.0)),
                ),
                panel(algorithms, "eval_reward", "reward on target contexts", None),
            ],
        }
    }

    /// The entropy of the context distribution per algorithm (fig. 5.4, right).
    pub fn entropy_from_summary(title: &str, algorithms: &[AlgorithmSummary]) -> LearningCurves {
        LearningCurves {
            title: title.to_string(),
            panels: vec![panel(
                algorithms,
                "context_entropy",
                "entropy of the context distribution (nats)",
                None,
            )],
        }
    }
}

/// A panel of metric `name` (one of [`SUMMARISED`]) for every algorithm.
pub fn panel(
    algorithms: &[AlgorithmSummary],
    name: &str,
    y_label: &str,
    y_range: Option<(f64, f64)>,
) -> Panel {
    let k = SUMMARISED
        .iter()
        .position(|m| *m == name)
        .unwrap_or_default();
    Panel {
        y_label: y_label.to_string(),
        y_range,
        curves: algorithms
            .iter()
            .map(|a| Curve {
                label: format!("{} ({} seeds)", a.algorithm, a.runs),
                points: a
                    .iterations
                    .iter()
                    .filter_map(|(it, b)| b[k].map(|b| (*it as f64, b.q)))
                    .collect(),
            })
            .collect(),
    }
}

impl Figure for LearningCurves {
    fn size(&self) -> (u32, u32) {
        (560 * self.panels.len().max(1) as u32, 440)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let root = root.titled(&self.title, (FONT, 22))?;
        let areas = root.split_evenly((1, self.panels.len().max(1)));
        for (panel, area) in self.panels.iter().zip(&areas) {
            draw_panel(panel, area)?;
        }
        Ok(())
    }
}

fn draw_panel<DB: DrawingBackend>(panel: &Panel, area: &DrawingArea<DB, Shift>) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let points = panel.curves.iter().flat_map(|c| &c.points);
    let x_max = points.clone().map(|p| p.0).fold(1.0, f64::max);
    let (y_lo, y_hi) = panel.y_range.unwrap_or_else(|| {
        let lo = points.clone().map(|p| p.1[0]).fold(f64::INFINITY, f64::min);
        let hi = points.map(|p| p.1[2]).fold(f64::NEG_INFINITY, f64::max);
        padded(lo, hi, 0.05)
    });
    let (y_lo, y_hi) = if panel.y_range.is_some() {
        padded(y_lo, y_hi, 0.02)
    } else {
        (y_lo, y_hi)
    };
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(62)
        .build_cartesian_2d(0.0..x_max, y_lo..y_hi)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE.mix(0.0))
        .x_desc("iteration")
        .x_labels((x_max as usize + 1).clamp(2, 10))
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_desc(panel.y_label.as_str())
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .draw()?;
    for (i, curve) in panel.curves.iter().enumerate() {
        let color = series_color(i);
        if curve.points.is_empty() {
            continue;
        }
        let band: Vec<(f64, f64)> = curve
            .points
            .iter()
            .map(|(x, q)| (*x, q[2]))
            .chain(curve.points.iter().rev().map(|(x, q)| (*x, q[0])))
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(
            band,
            color.mix(0.25).filled(),
        )))?;
        chart
            .draw_series(LineSeries::new(
                curve.points.iter().map(|(x, q)| (*x, q[1])),
                color.stroke_width(2),
            ))?
            .label(curve.label.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font((FONT, 14))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figures::{hex, svg_check};

    fn curve(label: &str, offset: f64) -> Curve {
        Curve {
            label: label.to_string(),
            points: (0..50)
                .map(|i| {
                    let m = (i as f64 / 50.0 + offset).min(1.0);
                    (i as f64, [m * 0.8, m, (m * 1.1).min(1.0)])
                })
                .collect(),
        }
    }

    #[test]
    fn one_line_and_one_band_per_algorithm() {
        let fig = LearningCurves {
            title: "test curves".into(),
            panels: vec![
                Panel {
                    y_label: "success".into(),
                    y_range: Some((0.0, 1.0)),
                    curves: vec![curve("sprl", 0.0), curve("creps", 0.2), curve("third", 0.1)],
                },
                Panel {
                    y_label: "reward".into(),
                    y_range: None,
                    curves: vec![curve("sprl", 0.0), curve("creps", 0.2), curve("third", 0.1)],
                },
            ],
        };
        let dir = std::env::temp_dir().join(format!("sprl-exp-curves-{}", std::process::id()));
        let [png, svg] = sprl_viz::save(&fig, &dir.join("curves")).expect("saved");
        assert_eq!(svg_check::png_size(&png), fig.size());
        let text = svg_check::svg_text(&svg);
        let lines = svg_check::count_by_attr(&text, "polyline", "stroke");
        let bands = svg_check::count_by_attr(&text, "polygon", "fill");
        for i in 0..3 {
            let c = hex(series_color(i));
            // Per panel: the median line and its legend sample.
            assert_eq!(
                lines.get(&c),
                Some(&4),
                "lines of series {i} ({c}): {lines:?}"
            );
            assert_eq!(
                bands.get(&c),
                Some(&2),
                "bands of series {i} ({c}): {bands:?}"
            );
        }
        assert!(
            !lines.contains_key(&hex(series_color(3))),
            "no fourth series"
        );
        for label in ["sprl", "creps", "third", "test curves", "iteration"] {
            assert!(text.contains(label), "{label} in the SVG");
        }
        std::fs::remove_dir_all(dir).ok();
    }
}
