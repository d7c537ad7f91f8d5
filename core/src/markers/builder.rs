//! Builds the markers of one update (see [`super`] for the conventions).

use std::sync::Arc;

use crate::config::Setting;
use crate::env::Point;
use crate::gaussian::Gaussian;
use crate::roles::UpdateResult;
use crate::scene::{BoxKind, EvaluationTraces, Scene, Scenery};

use super::ellipse::sigma_ellipse;
use super::marker::{Marker, Rgba, Shape};
use super::ns;
use super::view::ContextView;

/// Evaluation episodes traced for the markers (the first of the evaluation contexts).
pub const TRACED_EPISODES: usize = 5;

const TARGET: Rgba = Rgba([0.85, 0.2, 0.2, 0.8]);
const CURRENT: Rgba = Rgba([0.2, 0.4, 0.9, 0.8]);
const SURFACE: Rgba = Rgba([0.6, 0.6, 0.6, 0.3]);
const FRAME: Rgba = Rgba([0.3, 0.3, 0.3, 1.0]);
const SAMPLE: Rgba = Rgba([0.1, 0.1, 0.1, 0.8]);
const SUCCESS: Rgba = Rgba([0.1, 0.7, 0.2, 1.0]);
const FAILURE: Rgba = Rgba([0.9, 0.5, 0.0, 1.0]);
const ARM: Rgba = Rgba([0.4, 0.4, 0.45, 1.0]);
const TEXT: Rgba = Rgba([0.0, 0.0, 0.0, 1.0]);

/// Makes the markers of each update of one run.
#[derive(Debug, Clone)]
pub struct MarkerBuilder {
    scenery: Arc<dyn Scenery>,
    target: Gaussian,
    lower: Vec<f64>,
    upper: Vec<f64>,
    view: Option<ContextView>,
    /// Line width and point size: a fraction of the scene's extent.
    line: f64,
}

/// The smallest and largest corner (xy) of a scene's boxes, goal and start.
fn extent(scene: &Scene) -> ([f64; 2], [f64; 2]) {
    let mut min = [f64::INFINITY; 2];
    let mut max = [f64::NEG_INFINITY; 2];
    let mut add = |p: [f64; 2]| {
        for i in 0..2 {
            min[i] = min[i].min(p[i]);
            max[i] = max[i].max(p[i]);
        }
    };
    add([scene.goal[0], scene.goal[1]]);
    add([scene.start[0], scene.start[1]]);
    for b in &scene.boxes {
        let (s, c) = b.yaw.sin_cos();
        for (dx, dy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let (x, y) = (dx * b.half_extents[0], dy * b.half_extents[1]);
            add([b.centre[0] + c * x - s * y, b.centre[1] + s * x + c * y]);
        }
    }
    (min, max)
}

impl MarkerBuilder {
    /// The builder of a run of `setting` whose tasks look like `scenery`.
    pub fn new(setting: &Setting, scenery: Arc<dyn Scenery>) -> Self {
        let target = setting.target_context();
        let context = &setting.curriculum().context;
        let scene = scenery.scene(target.mean().as_slice());
        let (min, max) = extent(&scene);
        let diagonal = ((max[0] - min[0]).powi(2) + (max[1] - min[1]).powi(2)).sqrt();
        let view = (setting.context_dim() == 2).then(|| {
            ContextView::beside(
                [context.lower[0], context.lower[1]],
                [context.upper[0], context.upper[1]],
                min,
                max,
                scene.goal[2],
            )
        });
        MarkerBuilder {
            scenery,
            target,
            lower: context.lower.clone(),
            upper: context.upper.clone(),
            view,
            line: 0.004 * diagonal.max(f64::MIN_POSITIVE),
        }
    }

    /// The context view, for a two-dimensional context space.
    pub fn view(&self) -> Option<&ContextView> {
        self.view.as_ref()
    }

    /// The markers after `update`: `contexts` are the contexts sampled in its iteration,
    /// `traces` the latest traced evaluation (`None` before the first).
    pub fn build(
        &self,
        update: &UpdateResult,
        contexts: &[Vec<f64>],
        traces: Option<&EvaluationTraces>,
    ) -> Vec<Marker> {
        let mut out = Vec::new();
        let target_mean = self.clamped(self.target.mean().as_slice());
        let current_mean = self.clamped(update.context.mean().as_slice());
        self.scene(&mut out, ns::TARGET_SCENE, &target_mean, TARGET, false);
        self.scene(&mut out, ns::MEAN_SCENE, &current_mean, CURRENT, true);
        if let Some(view) = &self.view {
            self.context_view(&mut out, view, update, contexts);
        } else {
            // Contexts that are not drawn in a view: the goal of each sampled task.
            let goals = contexts
                .iter()
                .map(|c| self.scenery.scene(c).goal)
                .collect();
            out.push(self.points(ns::CONTEXTS, 0, goals));
        }
        if let Some(t) = traces {
            self.traces(&mut out, t);
        }
        out.push(self.label(update, traces));
        out
    }

    fn clamped(&self, c: &[f64]) -> Vec<f64> {
        c.iter()
            .zip(self.lower.iter().zip(&self.upper))
            .map(|(x, (lo, hi))| x.clamp(*lo, *hi))
            .collect()
    }

    /// The boxes and goal of the task at `c`: filled boxes (`outline` false) or, so that two
    /// scenes in one place stay apart, the outlines of their tops.
    fn scene(
        &self,
        out: &mut Vec<Marker>,
        namespace: &'static str,
        c: &[f64],
        color: Rgba,
        outline: bool,
    ) {
        let scene = self.scenery.scene(c);
        for (id, b) in scene.boxes.iter().enumerate() {
            if outline && b.kind != BoxKind::Surface {
                let (s, co) = b.yaw.sin_cos();
                let [hx, hy, hz] = b.half_extents;
                let top = [
                    (-1.0, -1.0),
                    (1.0, -1.0),
                    (1.0, 1.0),
                    (-1.0, 1.0),
                    (-1.0, -1.0),
                ]
                .iter()
                .map(|(dx, dy)| {
                    let (x, y) = (dx * hx, dy * hy);
                    [
                        b.centre[0] + co * x - s * y,
                        b.centre[1] + s * x + co * y,
                        b.centre[2] + hz,
                    ]
                })
                .collect();
                out.push(self.strip(namespace, id as i32, top, color));
                continue;
            }
            out.push(Marker {
                ns: namespace,
                id: id as i32,
                shape: Shape::Cube,
                position: b.centre,
                yaw: b.yaw,
                scale: b.half_extents.map(|h| 2.0 * h),
                color: match b.kind {
                    BoxKind::Surface => SURFACE,
                    BoxKind::Wall | BoxKind::Obstacle => color,
                },
                points: Vec::new(),
                text: String::new(),
            });
        }
        out.push(Marker {
            ns: namespace,
            id: scene.boxes.len() as i32,
            shape: Shape::Sphere,
            position: scene.goal,
            yaw: 0.0,
            scale: [4.0 * self.line; 3],
            color,
            points: Vec::new(),
            text: String::new(),
        });
    }

    fn context_view(
        &self,
        out: &mut Vec<Marker>,
        view: &ContextView,
        update: &UpdateResult,
        contexts: &[Vec<f64>],
    ) {
        let (lo, hi) = (view.lower, view.upper);
        let outline = [
            [lo[0], lo[1]],
            [hi[0], lo[1]],
            [hi[0], hi[1]],
            [lo[0], hi[1]],
            [lo[0], lo[1]],
        ];
        out.push(self.strip(
            ns::CONTEXT_VIEW,
            0,
            outline.iter().map(|c| view.to_world(*c)).collect(),
            FRAME,
        ));
        for (k, (g, color)) in [(&update.context, CURRENT), (&self.target, TARGET)]
            .into_iter()
            .enumerate()
        {
            let mean = [g.mean()[0], g.mean()[1]];
            let c = g.covariance();
            let cov = [c[(0, 0)], c[(0, 1)], c[(1, 0)], c[(1, 1)]];
            for (j, sigma) in [1.0, 2.0].into_iter().enumerate() {
                // A Gaussian's covariance is positive definite; an ellipse that cannot be
                // drawn is left empty rather than guessed.
                let points = sigma_ellipse(mean, cov, sigma)
                    .unwrap_or_default()
                    .into_iter()
                    .map(|p| view.to_world(p))
                    .collect();
                out.push(self.strip(ns::ELLIPSES, (2 * k + j) as i32, points, color));
            }
        }
        let samples = contexts
            .iter()
            .map(|c| view.to_world([c[0], c[1]]))
            .collect();
        out.push(self.points(ns::CONTEXTS, 0, samples));
    }

    fn traces(&self, out: &mut Vec<Marker>, traces: &EvaluationTraces) {
        for (id, e) in traces.episodes.iter().enumerate() {
            let color = if e.outcome.success { SUCCESS } else { FAILURE };
            out.push(self.strip(ns::TRAJECTORIES, id as i32, e.trace.path.clone(), color));
            if !e.trace.links.is_empty() {
                let mut arm = self.strip(ns::ARM, id as i32, e.trace.links.clone(), ARM);
                arm.scale = [2.0 * self.line; 3];
                out.push(arm);
            }
        }
    }

    fn label(&self, update: &UpdateResult, traces: Option<&EvaluationTraces>) -> Marker {
        let s = &update.summary;
        let mut text = format!(
            "update {}: alpha {:.3e}, mean reward {:.3}, success {:.2}",
            s.iteration, s.alpha, s.mean_reward, s.success_rate
        );
        if let Some(t) = traces {
            text.push_str(&format!("; trajectories of evaluation {}", t.iteration));
        }
        let scene = self.scenery.scene(self.target.mean().as_slice());
        let (min, max) = extent(&scene);
        Marker {
            ns: ns::LABEL,
            id: 0,
            shape: Shape::Text,
            position: [
                0.5 * (min[0] + max[0]),
                max[1] + 10.0 * self.line,
                scene.goal[2],
            ],
            yaw: 0.0,
            scale: [0.0, 0.0, 8.0 * self.line],
            color: TEXT,
            points: Vec::new(),
            text,
        }
    }

    fn strip(&self, namespace: &'static str, id: i32, points: Vec<Point>, color: Rgba) -> Marker {
        Marker {
            ns: namespace,
            id,
            shape: Shape::LineStrip,
            position: [0.0; 3],
            yaw: 0.0,
            scale: [self.line, 0.0, 0.0],
            color,
            points,
            text: String::new(),
        }
    }

    fn points(&self, namespace: &'static str, id: i32, points: Vec<Point>) -> Marker {
        Marker {
            ns: namespace,
            id,
            shape: Shape::Points,
            position: [0.0; 3],
            yaw: 0.0,
            scale: [2.0 * self.line, 2.0 * self.line, 0.0],
            color: SAMPLE,
            points,
            text: String::new(),
        }
    }
}
