//! The evolution of one run's context distribution: filled 3-sigma ellipses of the
//! two-dimensional Gaussian at chosen iterations (later iterations brighter), the target
//! distribution's 3-sigma ellipse dotted, over the context box (thesis figs. 5.2 and 5.6,
//! right). Contexts of more than two dimensions use the entropy curves of
//! [`super::curves::LearningCurves::entropy_from_summary`] instead (fig. 5.4).

use plotters::coord::Shift;
use plotters::prelude::*;
use sprl_viz::{DrawResult, FONT, Figure};

use super::viridis;
use crate::metrics::RunMetrics;

/// A two-dimensional Gaussian: mean and row-major covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct Gaussian2 {
    /// Mean.
    pub mean: [f64; 2],
    /// Covariance `[c00, c01, c10, c11]`.
    pub cov: [f64; 4],
}

impl Gaussian2 {
    /// From a mean of length 2 and a covariance of length 4, else `None`.
    pub fn new(mean: &[f64], cov: &[f64]) -> Option<Gaussian2> {
        Some(Gaussian2 {
            mean: mean.try_into().ok()?,
            cov: cov.try_into().ok()?,
        })
    }

    /// `n` points on the `k`-sigma ellipse `{mean + k L u : |u| = 1}` with `L L^T = cov`
    /// (from the eigen-decomposition of the symmetrised covariance; negative eigenvalues,
    /// which only rounding can produce, are treated as 0).
    pub fn ellipse(&self, k: f64, n: usize) -> Vec<(f64, f64)> {
        let a = self.cov[0];
        let b = 0.5 * (self.cov[1] + self.cov[2]);
        let d = self.cov[3];
        let half_trace = 0.5 * (a + d);
        let disc = (0.25 * (a - d) * (a - d) + b * b).sqrt();
        let l1 = (half_trace + disc).max(0.0);
        let l2 = (half_trace - disc).max(0.0);
        // Eigenvector of l1: (b, l1 - a), or the axis if b = 0.
        let (vx, vy) = if b.abs() > 1e-300 {
            let (x, y) = (b, l1 - a);
            let n = x.hypot(y);
            (x / n, y / n)
        } else if a >= d {
            (1.0, 0.0)
        } else {
            (0.0, 1.0)
        };
        let (s1, s2) = (k * l1.sqrt(), k * l2.sqrt());
        (0..n)
            .map(|i| {
                let t = std::f64::consts::TAU * i as f64 / n as f64;
                let (u, v) = (s1 * t.cos(), s2 * t.sin());
                (
                    self.mean[0] + u * vx - v * vy,
                    self.mean[1] + u * vy + v * vx,
                )
            })
            .collect()
    }
}

/// The frame every snapshot is drawn in: the context box and the target distribution.
#[derive(Debug, Clone, PartialEq)]
pub struct ContextFrame {
    /// Names of the two context dimensions (axis labels).
    pub names: [String; 2],
    /// Lower corner of the context box.
    pub lower: [f64; 2],
    /// Upper corner of the context box.
    pub upper: [f64; 2],
    /// The target distribution (dotted).
    pub target: Gaussian2,
}

/// The part of polygon `pts` inside the box `[lower, upper]` (Sutherland-Hodgman; the
/// ellipses are convex, so the result is one polygon), empty if none is inside.
pub fn clip_to_box(pts: &[(f64, f64)], lower: [f64; 2], upper: [f64; 2]) -> Vec<(f64, f64)> {
    let mut poly = pts.to_vec();
    // Each edge of the box: (axis, bound, keep values >= bound?).
    for (axis, bound, above) in [
        (0, lower[0], true),
        (0, upper[0], false),
        (1, lower[1], true),
        (1, upper[1], false),
    ] {
        let coord = |p: (f64, f64)| if axis == 0 { p.0 } else { p.1 };
        let inside = |p: (f64, f64)| {
            if above {
                coord(p) >= bound
            } else {
                coord(p) <= bound
            }
        };
        let cross = |a: (f64, f64), b: (f64, f64)| {
            let t = (bound - coord(a)) / (coord(b) - coord(a));
            (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
        };
        let input = std::mem::take(&mut poly);
        for (k, &cur) in input.iter().enumerate() {
            let prev = input[(k + input.len() - 1) % input.len()];
            match (inside(prev), inside(cur)) {
                (true, true) => poly.push(cur),
                (true, false) => poly.push(cross(prev, cur)),
                (false, true) => {
                    poly.push(cross(prev, cur));
                    poly.push(cur);
                }
                (false, false) => {}
            }
        }
    }
    poly
}

/// The figure: snapshots of the context distribution over the context box.
#[derive(Debug, Clone, PartialEq)]
pub struct ContextEvolution {
    /// Figure title.
    pub title: String,
    /// Box and target.
    pub frame: ContextFrame,
    /// `(iteration, distribution)` in increasing iteration order; `None` as iteration
    /// means the initial distribution (before the first update).
    pub snapshots: Vec<(Option<usize>, Gaussian2)>,
}

/// Up to `count` iterations spread evenly over `0..=last` (always the first and the last),
/// rounded to multiples of 10 when the run is long enough to make them readable.
pub fn chosen_iterations(last: usize, count: usize) -> Vec<usize> {
    if count <= 1 || last == 0 {
        return vec![last];
    }
    let mut its: Vec<usize> = (0..count)
        .map(|k| {
            let x = last as f64 * k as f64 / (count - 1) as f64;
            let r = if last >= 10 * count {
                (x / 10.0).round() * 10.0
            } else {
                x.round()
            };
            (r as usize).min(last)
        })
        .collect();
    its.dedup();
    its
}

impl ContextEvolution {
    /// Snapshots of `metrics` at `iterations` (those present), after the initial
    /// distribution if it is given.
    pub fn from_metrics(
        title: &str,
        frame: ContextFrame,
        initial: Option<Gaussian2>,
        metrics: &RunMetrics,
        iterations: &[usize],
    ) -> ContextEvolution {
        let mut snapshots: Vec<(Option<usize>, Gaussian2)> =
            initial.into_iter().map(|g| (None, g)).collect();
        for &it in iterations {
            if let Some(g) = metrics
                .context_gaussian(it)
                .and_then(|(m, c)| Gaussian2::new(&m, &c))
            {
                snapshots.push((Some(it), g));
            }
        }
        ContextEvolution {
            title: title.to_string(),
            frame,
            snapshots,
        }
    }

    /// The fill colour of snapshot `i`: viridis, darkest first.
    pub fn color(&self, i: usize) -> RGBColor {
        let n = self.snapshots.len();
        viridis(if n <= 1 {
            1.0
        } else {
            i as f64 / (n - 1) as f64
        })
    }
}

impl Figure for ContextEvolution {
    fn size(&self) -> (u32, u32) {
        (760, 520)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let root = root.titled(&self.title, (FONT, 20))?;
        let ContextFrame {
            names,
            lower,
            upper,
            target,
        } = &self.frame;
        let (plot, legend) = root.split_horizontally(600);
        let mut chart = ChartBuilder::on(&plot)
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(62)
            .build_cartesian_2d(lower[0]..upper[0], lower[1]..upper[1])?;
        chart
            .configure_mesh()
            .light_line_style(WHITE.mix(0.0))
            .x_desc(names[0].as_str())
            .y_desc(names[1].as_str())
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .draw()?;
        let clip = |pts: Vec<(f64, f64)>| -> Vec<(f64, f64)> {
            pts.into_iter()
                .map(|(x, y)| (x.clamp(lower[0], upper[0]), y.clamp(lower[1], upper[1])))
                .collect()
        };
        // Larger ellipses first, so that a later, wider distribution does not hide an
        // earlier, narrower one; colours still follow the iteration.
        let mut order: Vec<usize> = (0..self.snapshots.len()).collect();
        let det = |g: &Gaussian2| g.cov[0] * g.cov[3] - g.cov[1] * g.cov[2];
        order.sort_by(|&a, &b| det(&self.snapshots[b].1).total_cmp(&det(&self.snapshots[a].1)));
        for i in order {
            let g = &self.snapshots[i].1;
            let c = self.color(i);
            let pts = clip(g.ellipse(3.0, 120));
            if pts.is_empty() {
                continue;
            }
            chart.draw_series(std::iter::once(Polygon::new(
                pts.clone(),
                c.mix(0.55).filled(),
            )))?;
            let mut outline = pts;
            outline.push(outline[0]);
            chart.draw_series(LineSeries::new(outline, c.stroke_width(1)))?;
        }
        let mut target = clip(target.ellipse(3.0, 120));
        if let Some(&first) = target.first() {
            target.push(first);
            chart.draw_series(DashedLineSeries::new(target, 4, 4, BLACK.stroke_width(2)))?;
        }

        // Legend: one swatch per snapshot, the target last.
        let row = 24;
        for (i, (it, _)) in self.snapshots.iter().enumerate() {
            let y = 30 + row * i as i32;
            let label = it.map_or("initial".to_string(), |it| format!("iteration {it}"));
            legend.draw(&Rectangle::new(
                [(8, y), (30, y + 14)],
                self.color(i).mix(0.8).filled(),
            ))?;
            legend.draw(&Text::new(label, (38, y), (FONT, 14)))?;
        }
        let y = 30 + row * self.snapshots.len() as i32 + 7;
        for x in [8, 17, 26] {
            legend.draw(&PathElement::new(
                vec![(x, y), (x + 4, y)],
                BLACK.stroke_width(2),
            ))?;
        }
        legend.draw(&Text::new("target", (38, y - 7), (FONT, 14)))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figures::{hex, svg_check};

    #[test]
    fn axis_aligned_ellipse_has_3_sigma_extent() {
        let g = Gaussian2::new(&[1.0, 2.0], &[4.0, 0.0, 0.0, 0.01]).expect("2-d");
        let pts = g.ellipse(3.0, 360);
        let max_x = pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
        let max_y = pts.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        assert!((max_x - (1.0 + 3.0 * 2.0)).abs() < 1e-9, "{max_x}");
        assert!((max_y - (2.0 + 3.0 * 0.1)).abs() < 1e-4, "{max_y}");
    }

    #[test]
    fn correlated_ellipse_points_have_mahalanobis_distance_k() {
        let cov = [2.0, 0.8, 0.8, 1.0];
        let g = Gaussian2::new(&[0.5, -0.5], &cov).expect("2-d");
        let det = cov[0] * cov[3] - cov[1] * cov[2];
        for (x, y) in g.ellipse(3.0, 37) {
            let (dx, dy) = (x - 0.5, y + 0.5);
            let m = (cov[3] * dx * dx - 2.0 * cov[1] * dx * dy + cov[0] * dy * dy) / det;
            assert!((m.sqrt() - 3.0).abs() < 1e-9, "{}", m.sqrt());
        }
    }

    #[test]
    fn clipping_keeps_the_inside_of_the_box() {
        let square = [(-2.0, -2.0), (2.0, -2.0), (2.0, 2.0), (-2.0, 2.0)];
        let clipped = clip_to_box(&square, [0.0, -1.0], [5.0, 1.0]);
        let xs: Vec<f64> = clipped.iter().map(|p| p.0).collect();
        let ys: Vec<f64> = clipped.iter().map(|p| p.1).collect();
        assert_eq!(clipped.len(), 4, "{clipped:?}");
        assert!(xs.iter().all(|x| (0.0..=2.0).contains(x)));
        assert!(ys.iter().all(|y| (-1.0..=1.0).contains(y)));
        assert!(clip_to_box(&square, [3.0, 3.0], [4.0, 4.0]).is_empty());
        assert_eq!(
            clip_to_box(&square, [-5.0, -5.0], [5.0, 5.0]),
            square.to_vec()
        );
    }

    #[test]
    fn chosen_iterations_cover_the_run() {
        assert_eq!(
            chosen_iterations(349, 8),
            vec![0, 50, 100, 150, 200, 250, 300, 349]
        );
        assert_eq!(chosen_iterations(5, 8), vec![0, 1, 2, 3, 4, 5]);
        assert_eq!(chosen_iterations(0, 8), vec![0]);
    }

    #[test]
    fn one_ellipse_per_snapshot_and_a_dotted_target() {
        let snaps: Vec<(Option<usize>, Gaussian2)> = (0..5)
            .map(|i| {
                let t = i as f64 / 4.0;
                let g = Gaussian2::new(
                    &[-4.0 * t, 0.25 - 0.05 * t],
                    &[7.0 * (1.0 - t) + 0.1, 0.0, 0.0, 0.003],
                )
                .expect("2-d");
                (if i == 0 { None } else { Some(i * 10) }, g)
            })
            .collect();
        let fig = ContextEvolution {
            title: "context".into(),
            frame: ContextFrame {
                names: ["gate x".into(), "gate half-width".into()],
                lower: [-5.0, 0.1],
                upper: [5.0, 0.5],
                target: Gaussian2::new(&[-4.0, 0.2], &[0.1, 0.0, 0.0, 0.001]).expect("2-d"),
            },
            snapshots: snaps,
        };
        let dir = std::env::temp_dir().join(format!("sprl-exp-context-{}", std::process::id()));
        let [png, svg] = sprl_viz::save(&fig, &dir.join("context")).expect("saved");
        assert_eq!(svg_check::png_size(&png), fig.size());
        let text = svg_check::svg_text(&svg);
        let fills = svg_check::count_by_attr(&text, "polygon", "fill");
        for i in 0..5 {
            assert_eq!(
                fills.get(&hex(fig.color(i))),
                Some(&1),
                "snapshot {i}: {fills:?}"
            );
        }
        assert!(
            text.contains("iteration 40") && text.contains("initial") && text.contains("target")
        );
        // The dashed target is many short black segments.
        let black = svg_check::count_by_attr(&text, "polyline", "stroke")
            .get("#000000")
            .copied()
            .unwrap_or(0);
        assert!(black > 10, "dashed target: {black} black polylines");
        std::fs::remove_dir_all(dir).ok();
    }
}
