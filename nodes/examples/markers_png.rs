//! A headless drawing of one update's markers from a bag: the `visualization_msgs/MarkerArray`
//! recorded on `/sprl/markers`, decoded from the bag's bytes and drawn from above (the xy-plane
//! of the fixed frame `map`): boxes as their rotated footprints, spheres and points as dots,
//! line strips as lines, the text marker as the caption. What RViz or Foxglove would show with a
//! top-down camera, without a display.
//!
//! ```text
//! cargo run --release -p sprl-nodes --example markers_png -- BAG [--index K] [--out STEM]
//! ```
//!
//! `--index K`: the K-th array of the bag (default: the last); writes `STEM.png` and
//! `STEM.svg` (default `docs/figures/markers`).

use std::error::Error;
use std::path::PathBuf;

use plotters::coord::Shift;
use plotters::prelude::*;
use sprl_msgs::foreign::visualization_msgs::{Marker, MarkerArray, marker_type};
use sprl_viz::{DrawResult, FONT, Figure};

struct MarkerFigure {
    markers: Vec<Marker>,
    caption: String,
    x: (f64, f64),
    y: (f64, f64),
}

fn color(m: &Marker) -> RGBAColor {
    let c = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    RGBColor(c(m.color.r), c(m.color.g), c(m.color.b)).mix(f64::from(m.color.a))
}

/// The four corners of a box marker's footprint.
fn footprint(m: &Marker) -> Vec<(f64, f64)> {
    let q = m.pose.orientation;
    let yaw = 2.0 * q.z.atan2(q.w);
    let (s, c) = yaw.sin_cos();
    let (hx, hy) = (0.5 * m.scale.x, 0.5 * m.scale.y);
    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|(dx, dy)| {
            let (x, y) = (dx * hx, dy * hy);
            (
                m.pose.position.x + c * x - s * y,
                m.pose.position.y + s * x + c * y,
            )
        })
        .collect()
}

impl Figure for MarkerFigure {
    fn size(&self) -> (u32, u32) {
        let aspect = (self.x.1 - self.x.0) / (self.y.1 - self.y.0);
        (1400, (1400.0 / aspect).clamp(300.0, 1400.0) as u32 + 60)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption(&self.caption, (FONT, 18))
            .margin(15)
            .x_label_area_size(30)
            .y_label_area_size(45)
            .build_cartesian_2d(self.x.0..self.x.1, self.y.0..self.y.1)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x (frame map)")
            .y_desc("y")
            .label_style((FONT, 12))
            .draw()?;
        for m in &self.markers {
            let col = color(m);
            let points: Vec<(f64, f64)> = m.points.iter().map(|p| (p.x, p.y)).collect();
            match m.marker_type {
                marker_type::CUBE => {
                    chart.draw_series(std::iter::once(Polygon::new(footprint(m), col.filled())))?;
                }
                marker_type::SPHERE => {
                    chart.draw_series(std::iter::once(Circle::new(
                        (m.pose.position.x, m.pose.position.y),
                        6,
                        col.filled(),
                    )))?;
                }
                marker_type::LINE_STRIP => {
                    chart.draw_series(std::iter::once(PathElement::new(
                        points,
                        col.stroke_width(2),
                    )))?;
                }
                marker_type::POINTS | marker_type::SPHERE_LIST => {
                    chart.draw_series(points.iter().map(|p| Circle::new(*p, 2, col.filled())))?;
                }
                _ => {}
            }
        }
        Ok(())
    }
}

fn main() -> Result<(), Box<dyn Error>> {
    let mut args = std::env::args().skip(1);
    let bag = PathBuf::from(
        args.next()
            .ok_or("usage: markers_png BAG [--index K] [--out STEM]")?,
    );
    let mut index: Option<usize> = None;
    let mut out = PathBuf::from("docs/figures/markers");
    while let Some(a) = args.next() {
        let mut value = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--index" => index = Some(value()?.parse()?),
            "--out" => out = PathBuf::from(value()?),
            other => return Err(format!("unknown argument {other}").into()),
        }
    }
    let mut arrays = Vec::new();
    sprl_rosbag::BagInfo::read_with_messages(&bag, |m| {
        if m.topic == "/sprl/markers" {
            arrays.push(m.data.to_vec());
        }
    })?;
    let k = index.unwrap_or(arrays.len().saturating_sub(1));
    let bytes = arrays.get(k).ok_or(format!(
        "{}: no marker array {k} ({} recorded)",
        bag.display(),
        arrays.len()
    ))?;
    let array: MarkerArray = sprl_msgs::decode(bytes)?;
    let mut x = (f64::INFINITY, f64::NEG_INFINITY);
    let mut y = x;
    let mut grow = |px: f64, py: f64| {
        x = (x.0.min(px), x.1.max(px));
        y = (y.0.min(py), y.1.max(py));
    };
    for m in &array.markers {
        match m.marker_type {
            marker_type::TEXT_VIEW_FACING => {}
            marker_type::CUBE => footprint(m).iter().for_each(|(a, b)| grow(*a, *b)),
            _ if m.points.is_empty() => grow(m.pose.position.x, m.pose.position.y),
            _ => m.points.iter().for_each(|p| grow(p.x, p.y)),
        }
    }
    let pad = 0.03 * (x.1 - x.0).max(y.1 - y.0);
    let caption = array
        .markers
        .iter()
        .find(|m| m.marker_type == marker_type::TEXT_VIEW_FACING)
        .map_or_else(String::new, |m| m.text.clone());
    let figure = MarkerFigure {
        markers: array.markers,
        caption: format!(
            "{} [array {k} of {}]: {caption}",
            bag.display(),
            arrays.len()
        ),
        x: (x.0 - pad, x.1 + pad),
        y: (y.0 - pad, y.1 + pad),
    };
    let [png, svg] = sprl_viz::save(&figure, &out)?;
    println!("wrote {}, {}", png.display(), svg.display());
    Ok(())
}
