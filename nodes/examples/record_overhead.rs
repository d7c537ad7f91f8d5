//! Recording overhead of `sprl train`: the same in-process run (gate-precision by default)
//! without the rosbag2 recorder, recorded without markers (`update.markers: false`) and recorded
//! with them (the default), in turn, several times; the wall time of each iteration and the
//! bag's size after it.
//!
//! ```text
//! cargo run --release -p sprl-nodes --example record_overhead -- [--setting NAME]
//!     [--iterations N] [--reps R] [--out DIR]
//! ```
//!
//! Writes `<out>/record_overhead.csv` (rep, mode, iteration, elapsed_s, bag_bytes) and the
//! figure `<out>/record_overhead.{png,svg}` (elapsed time and bag size against iteration), and
//! prints, per recorded mode, the median wall times, the overhead and the bag size per
//! iteration. Default out: `results/record_overhead`.

use std::error::Error;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use plotters::coord::Shift;
use plotters::prelude::*;
use sprl_core::bus::BusMessage;
use sprl_core::config::Setting;
use sprl_core::runner::{self, RunOptions};
use sprl_core::sink::{self, SinkError};
use sprl_nodes::bag::bus_recorder::{Recorder, RunIdentity};
use sprl_viz::{DrawResult, FONT, Figure, series_color};

/// How a run is recorded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// `--no-record`.
    NoRecord,
    /// Recorded, `update.markers: false`.
    NoMarkers,
    /// Recorded with the markers.
    Markers,
}

impl Mode {
    const ALL: [Mode; 3] = [Mode::NoRecord, Mode::NoMarkers, Mode::Markers];

    fn label(self) -> &'static str {
        match self {
            Mode::NoRecord => "no-record",
            Mode::NoMarkers => "recorded, no markers",
            Mode::Markers => "recorded with markers",
        }
    }

    fn recorded(self) -> bool {
        self != Mode::NoRecord
    }
}

/// One run: per update, seconds since the start and the bag's bytes so far.
struct Trace {
    mode: Mode,
    points: Vec<(i64, f64, u64)>,
    wall: f64,
    /// Seconds spent inside the recorder (create, record, finish).
    in_recorder: f64,
    bag_bytes: u64,
}

fn dir_bytes(dir: &Path) -> u64 {
    std::fs::read_dir(dir).map_or(0, |entries| {
        entries
            .filter_map(Result::ok)
            .filter_map(|e| e.metadata().ok())
            .map(|m| m.len())
            .sum()
    })
}

fn run_once(setting: &Setting, mode: Mode, bag: &Path) -> Result<Trace, Box<dyn Error>> {
    let mut setting = setting.clone();
    setting.set("update.markers", &(mode == Mode::Markers).to_string())?;
    let setting = &setting;
    let bag = mode.recorded().then_some(bag);
    let env = sprl_envs::build_environment(setting)?;
    let run_id = sprl_nodes::shell::default_run_id(setting, 1);
    let start = Instant::now();
    let mut in_recorder = std::time::Duration::ZERO;
    let mut recorder = match bag {
        Some(dir) => Some(Recorder::create(
            dir,
            RunIdentity {
                setting,
                seed: 1,
                run_id: &run_id,
                resumed_from: None,
            },
        )?),
        None => None,
    };
    let mut points = Vec::new();
    runner::train(
        setting,
        env,
        RunOptions {
            seed: 1,
            workers: 1,
            scenery: bag.map(|_| sprl_envs::build_scenery(setting)).transpose()?,
        },
        &mut sink::from_fn(|msg| {
            if let Some(rec) = recorder.as_mut() {
                let t = Instant::now();
                rec.record(msg).map_err(|e| SinkError::Record {
                    bag: rec.dir().to_path_buf(),
                    source: Box::new(e),
                })?;
                in_recorder += t.elapsed();
            }
            if let BusMessage::Update(u) = msg {
                let bytes = bag.map_or(0, dir_bytes);
                points.push((u.iteration, start.elapsed().as_secs_f64(), bytes));
            }
            Ok(())
        }),
    )?;
    if let Some(rec) = recorder {
        let t = Instant::now();
        rec.finish()?;
        in_recorder += t.elapsed();
    }
    let wall = start.elapsed().as_secs_f64();
    Ok(Trace {
        mode,
        points,
        wall,
        in_recorder: in_recorder.as_secs_f64(),
        bag_bytes: bag.map_or(0, dir_bytes),
    })
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

struct OverheadFigure<'a> {
    setting: &'a str,
    traces: &'a [Trace],
}

impl Figure for OverheadFigure<'_> {
    fn size(&self) -> (u32, u32) {
        (1200, 500)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        let (left, right) = root.split_horizontally(600);
        let last = self
            .traces
            .iter()
            .flat_map(|t| t.points.last())
            .map(|p| p.0)
            .max()
            .unwrap_or(1) as f64;
        let wall = self.traces.iter().map(|t| t.wall).fold(0.0, f64::max);
        let mut chart = ChartBuilder::on(&left)
            .caption(
                format!("{}: wall time with and without recording", self.setting),
                (FONT, 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..last + 1.0, 0.0..wall * 1.05)?;
        chart
            .configure_mesh()
            .x_desc("iteration")
            .y_desc("elapsed (s)")
            .label_style((FONT, 13))
            .draw()?;
        for (index, mode) in Mode::ALL.into_iter().enumerate() {
            let color = series_color(index);
            let label = mode.label();
            for (k, t) in self.traces.iter().filter(|t| t.mode == mode).enumerate() {
                let series = chart.draw_series(LineSeries::new(
                    t.points.iter().map(|p| (p.0 as f64, p.1)),
                    color.stroke_width(2),
                ))?;
                if k == 0 {
                    series.label(label).legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2))
                    });
                }
            }
        }
        chart
            .configure_series_labels()
            .label_font((FONT, 14))
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
        let mib = |b: u64| b as f64 / (1024.0 * 1024.0);
        let top = self
            .traces
            .iter()
            .map(|t| mib(t.bag_bytes))
            .fold(0.0, f64::max);
        let mut chart = ChartBuilder::on(&right)
            .caption("bag size", (FONT, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..last + 1.0, 0.0..top * 1.05 + 1e-9)?;
        chart
            .configure_mesh()
            .x_desc("iteration")
            .y_desc("MiB after the iteration's update")
            .label_style((FONT, 13))
            .draw()?;
        for (index, mode) in Mode::ALL.into_iter().enumerate().skip(1) {
            if let Some(t) = self.traces.iter().find(|t| t.mode == mode) {
                chart.draw_series(LineSeries::new(
                    t.points.iter().map(|p| (p.0 as f64, mib(p.2))),
                    series_color(index).stroke_width(2),
                ))?;
            }
        }
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    let mut setting_name = "gate-precision".to_string();
    let mut iterations: Option<usize> = None;
    let mut reps = 3usize;
    let mut out = PathBuf::from("results/record_overhead");
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--setting" => setting_name = value()?,
            "--iterations" => iterations = Some(value()?.parse()?),
            "--reps" => reps = value()?.parse()?,
            "--out" => out = PathBuf::from(value()?),
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let mut setting = Setting::builtin(&setting_name)?;
    if let Some(n) = iterations {
        setting.set("update.iterations", &n.to_string())?;
    }
    std::fs::create_dir_all(&out)?;
    let bags = out.join("bags");
    if bags.exists() {
        std::fs::remove_dir_all(&bags)?;
    }
    let mut traces = Vec::new();
    for rep in 0..reps {
        // Rotate which goes first, so drift in machine load hits all alike.
        let mut order = Mode::ALL;
        order.rotate_left(rep % 3);
        for mode in order {
            let bag = bags.join(format!("rep{rep}-{mode:?}"));
            let t = run_once(&setting, mode, &bag)?;
            eprintln!(
                "rep {rep} {}: {:.2} s ({:.3} s in the recorder)",
                mode.label(),
                t.wall,
                t.in_recorder
            );
            traces.push(t);
        }
    }
    let mut csv = std::io::BufWriter::new(std::fs::File::create(out.join("record_overhead.csv"))?);
    writeln!(csv, "rep,mode,iteration,elapsed_s,bag_bytes")?;
    for (k, t) in traces.iter().enumerate() {
        let mode = t.mode.label();
        for (i, s, b) in &t.points {
            writeln!(csv, "{},{mode},{i},{s:e},{b}", k / 3)?;
        }
    }
    csv.flush()?;
    let walls = |m: Mode| -> Vec<f64> {
        traces
            .iter()
            .filter(|t| t.mode == m)
            .map(|t| t.wall)
            .collect()
    };
    let without = median(walls(Mode::NoRecord));
    let u = setting.update();
    let batches = sprl_core::step::iterations(&setting).count();
    for mode in [Mode::NoMarkers, Mode::Markers] {
        let with = median(walls(mode));
        let in_recorder = median(
            traces
                .iter()
                .filter(|t| t.mode == mode)
                .map(|t| t.in_recorder)
                .collect(),
        );
        let bytes = traces
            .iter()
            .find(|t| t.mode == mode)
            .map_or(0, |t| t.bag_bytes);
        println!(
            "{setting_name}, {} iterations (+{} pre-fill batches), {reps} reps, {}: median wall {with:.2} s, {without:.2} s without recording ({:+.1} %), of which {in_recorder:.2} s ({:.2} ms per iteration) inside the recorder; bag {:.2} MiB, {:.1} KiB per iteration",
            u.iterations,
            batches - u.iterations,
            mode.label(),
            100.0 * (with - without) / without,
            1e3 * in_recorder / batches as f64,
            bytes as f64 / (1024.0 * 1024.0),
            bytes as f64 / 1024.0 / batches as f64
        );
    }
    let [png, svg] = sprl_viz::save(
        &OverheadFigure {
            setting: &setting_name,
            traces: &traces,
        },
        &out.join("record_overhead"),
    )?;
    println!("wrote {}, {}", png.display(), svg.display());
    Ok(())
}
