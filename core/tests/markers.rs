//! The marker builder alone (no environment of `sprl-envs`, no DDS): a gate-precision run of
//! a few updates on a stand-in environment of the gate's dimensions, markers on. Every update
//! sends one marker set just before its update; the keys `(namespace, id)` are the same in every
//! set; the sigma ellipses, mapped back from the context view, lie on the contours of the update's
//! context distribution and of the target; the sampled contexts are the iteration's requests';
//! the trajectories are the traced evaluation paths; the metrics are those of the run without
//! markers.

use std::sync::Arc;

use nalgebra::{Matrix2, Vector2};
use sprl_core::bus::BusMessage;
use sprl_core::config::Setting;
use sprl_core::env::{EnvError, Environment, Outcome, Point};
use sprl_core::gaussian::Gaussian;
use sprl_core::markers::{Marker, MarkerBuilder, TRACED_EPISODES, ns};
use sprl_core::roles::{IterationSummary, UpdateResult};
use sprl_core::runner::{self, RunOptions};
use sprl_core::scene::{BoxKind, Scene, SceneBox, Scenery};
use sprl_core::seed::StreamRng;
use sprl_core::sink;

/// A stand-in for the gate: reward `-|theta|^2 - |c|^2`, a path of three points.
#[derive(Debug)]
struct Quadratic;

impl Environment for Quadratic {
    fn name(&self) -> &str {
        "quadratic"
    }
    fn context_dim(&self) -> usize {
        2
    }
    fn theta_dim(&self) -> usize {
        14
    }
    fn rollout(
        &self,
        context: &[f64],
        theta: &[f64],
        _rng: &mut StreamRng,
        trace: Option<&mut Vec<Point>>,
    ) -> Result<Outcome, EnvError> {
        self.check_inputs(context, theta)?;
        if let Some(t) = trace {
            t.extend([
                [0.0, 5.0, 0.0],
                [theta[0], 2.5, 0.0],
                [context[0], 0.0, 0.0],
            ]);
        }
        let reward = -theta.iter().map(|x| x * x).sum::<f64>() - context[0] * context[0];
        Ok(Outcome {
            reward,
            success: reward > -1.0,
        })
    }
}

/// One wall box whose length is the context's first entry.
#[derive(Debug)]
struct OneBox;

impl Scenery for OneBox {
    fn scene(&self, c: &[f64]) -> Scene {
        Scene {
            boxes: vec![SceneBox {
                kind: BoxKind::Wall,
                centre: [c[0], 2.5, 0.0],
                half_extents: [1.0, 0.05, 0.05],
                yaw: 0.0,
            }],
            goal: [0.0; 3],
            start: [0.0, 5.0, 0.0],
        }
    }
}

struct Run {
    summaries: Vec<IterationSummary>,
    /// Per update: its result, the iteration's contexts, its markers.
    updates: Vec<(UpdateResult, Vec<Vec<f64>>, Vec<Marker>)>,
}

fn run(setting: &Setting, markers: bool) -> Run {
    let mut summaries = Vec::new();
    let mut updates = Vec::new();
    let mut contexts = Vec::new();
    let mut pending: Option<Vec<Marker>> = None;
    runner::train(
        setting,
        Arc::new(Quadratic),
        RunOptions {
            seed: 4,
            workers: 1,
            scenery: markers.then(|| Arc::new(OneBox) as Arc<dyn Scenery>),
        },
        &mut sink::from_fn(|m| {
            match m {
                BusMessage::Contexts(_) => contexts.clear(),
                BusMessage::Requests(rs) => contexts.extend(rs.iter().map(|r| r.context.clone())),
                BusMessage::Markers { iteration, markers } => {
                    assert!(pending.is_none(), "two marker sets before an update");
                    assert!(iteration >= 0);
                    pending = Some(markers.to_vec());
                }
                BusMessage::Update(u) => {
                    summaries.push(u.summary.clone());
                    if markers {
                        let m = pending
                            .take()
                            .expect("the markers come before their update");
                        updates.push((u.clone(), contexts.clone(), m));
                    }
                }
                BusMessage::Results(_) => {}
            }
            Ok(())
        }),
    )
    .unwrap();
    Run { summaries, updates }
}

fn on_contour(points: &[Point], g: &Gaussian, sigma: f64, builder: &MarkerBuilder) -> f64 {
    let view = builder.view().expect("a 2-D context view");
    let c = g.covariance();
    let inv = Matrix2::new(c[(0, 0)], c[(0, 1)], c[(1, 0)], c[(1, 1)])
        .try_inverse()
        .unwrap();
    let mean = Vector2::new(g.mean()[0], g.mean()[1]);
    points
        .iter()
        .map(|p| {
            let x = view.to_context(*p);
            let d = Vector2::new(x[0], x[1]) - mean;
            ((d.transpose() * inv * d)[(0, 0)] - sigma * sigma).abs() / (sigma * sigma)
        })
        .fold(0.0, f64::max)
}

#[test]
fn markers_show_each_update_and_change_nothing() {
    let mut setting = Setting::builtin("gate-precision").unwrap();
    setting.set("update.iterations", "3").unwrap();
    let with = run(&setting, true);
    let without = run(&setting, false);
    assert_eq!(
        with.summaries, without.summaries,
        "markers changed a metric"
    );
    assert_eq!(with.updates.len(), 3);

    let builder = MarkerBuilder::new(&setting, Arc::new(OneBox));
    let keys = |m: &[Marker]| -> Vec<(&str, i32)> { m.iter().map(|m| (m.ns, m.id)).collect() };
    let first = keys(&with.updates[0].2);
    let target = setting.target_context();
    for (u, contexts, markers) in &with.updates {
        assert_eq!(keys(markers), first, "update {}: other keys", u.iteration);
        let find = |namespace: &str, id: i32| {
            markers
                .iter()
                .find(|m| m.ns == namespace && m.id == id)
                .unwrap_or_else(|| panic!("no marker {namespace}/{id}"))
        };
        for (id, g, sigma) in [
            (0, &u.context, 1.0),
            (1, &u.context, 2.0),
            (2, &target, 1.0),
            (3, &target, 2.0),
        ] {
            let e = find(ns::ELLIPSES, id);
            let worst = on_contour(&e.points, g, sigma, &builder);
            assert!(
                worst < 1e-9,
                "update {}: ellipse {id} off by {worst}",
                u.iteration
            );
        }
        let view = builder.view().unwrap();
        let sampled: Vec<Point> = contexts
            .iter()
            .map(|c| view.to_world([c[0], c[1]]))
            .collect();
        assert_eq!(find(ns::CONTEXTS, 0).points, sampled);
        assert_eq!(sampled.len(), 100);
        // The current task's wall sits at the clamped mean of the new distribution.
        let mean = u.context.mean();
        let lower = &setting.curriculum().context.lower;
        let upper = &setting.curriculum().context.upper;
        let x = mean[0].clamp(lower[0], upper[0]);
        let outline = &find(ns::MEAN_SCENE, 0).points;
        assert!((outline[0][0] - (x - 1.0)).abs() < 1e-12);
        let paths: Vec<&Marker> = markers
            .iter()
            .filter(|m| m.ns == ns::TRAJECTORIES)
            .collect();
        assert_eq!(paths.len(), TRACED_EPISODES);
        for p in paths {
            assert_eq!(p.points.len(), 3);
            assert_eq!(p.points[0], [0.0, 5.0, 0.0]);
        }
    }
    // Scenes of the target: its mean, not the current one.
    let t = &with.updates[0].2;
    let wall = t
        .iter()
        .find(|m| m.ns == ns::TARGET_SCENE && m.id == 0)
        .unwrap();
    assert_eq!(wall.position[0], target.mean()[0]);
}
