//! `sprl plot` on an experiment directory: the summary tables and figures are written, the
//! figures are valid PNG/SVG with one series per algorithm, and what cannot be drawn is
//! reported rather than silently left out.

mod common;

use std::collections::BTreeMap;

use common::{FakeTrainer, run, temp};
use sprl_experiments::{layout, plot};

fn count_by_attr(svg: &str, tag: &str, attr: &str) -> BTreeMap<String, usize> {
    let mut counts = BTreeMap::new();
    for el in svg.split(&format!("<{tag} ")).skip(1) {
        let el = el.split('>').next().unwrap_or("");
        if let Some(rest) = el.split(&format!("{attr}=\"")).nth(1) {
            let v = rest.split('"').next().unwrap_or("").to_string();
            *counts.entry(v).or_insert(0) += 1;
        }
    }
    counts
}

fn hex(c: plotters::style::RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

fn assert_png(path: &std::path::Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    assert_eq!(&bytes[12..16], b"IHDR");
}

#[test]
fn experiment_figures_have_one_series_per_algorithm() {
    let out = temp("plot");
    let t = FakeTrainer::new("gate-precision");
    run(&out, 1..=3, 2, &t);
    let result = plot::plot(&out).expect("plotted");

    let summary = std::fs::read_to_string(out.join(layout::SUMMARY_FILE)).unwrap();
    // Header plus 12 iterations for each of the two algorithms.
    assert_eq!(summary.lines().count(), 1 + 2 * 12);
    let table = std::fs::read_to_string(out.join(layout::FINAL_TABLE_FILE)).unwrap();
    assert!(
        table.contains("| sprl | 3 |") && table.contains("| creps | 3 |"),
        "{table}"
    );

    let figures = out.join(layout::FIGURES_DIR);
    for stem in ["learning-curves", "context-entropy", "context-evolution"] {
        assert_png(&figures.join(format!("{stem}.png")));
        assert!(result.files.contains(&figures.join(format!("{stem}.svg"))));
    }
    // Algorithms are summarised in name order: creps is series 0, sprl series 1.
    let svg = std::fs::read_to_string(figures.join("learning-curves.svg")).unwrap();
    let lines = count_by_attr(&svg, "polyline", "stroke");
    let bands = count_by_attr(&svg, "polygon", "fill");
    for i in 0..2 {
        let c = hex(sprl_viz::series_color(i));
        assert_eq!(bands.get(&c), Some(&2), "one band per panel: {bands:?}");
        assert_eq!(
            lines.get(&c),
            Some(&4),
            "line and legend per panel: {lines:?}"
        );
    }
    assert!(!lines.contains_key(&hex(sprl_viz::series_color(2))));
    assert!(svg.contains("creps (3 seeds)") && svg.contains("sprl (3 seeds)"));

    // Initial distribution plus up to 8 snapshots of iterations 0..=11.
    let svg = std::fs::read_to_string(figures.join("context-evolution.svg")).unwrap();
    assert!(
        svg.contains("initial") && svg.contains("iteration 11"),
        "snapshots"
    );
    assert_eq!(
        svg.matches("<polygon").count(),
        1 + 8,
        "one filled ellipse per snapshot"
    );

    // The fake runs have no policy.json: trajectories are reported as not drawn.
    assert!(
        result.skipped.iter().any(|s| s.contains("trajectories")),
        "{:?}",
        result.skipped
    );
    std::fs::remove_dir_all(out).ok();
}

#[test]
fn plot_refuses_a_directory_without_results() {
    let dir = temp("plot-empty");
    std::fs::create_dir_all(&dir).unwrap();
    let e = plot::plot(&dir).unwrap_err();
    assert!(e.to_string().contains("neither an experiment"), "{e}");
    std::fs::remove_dir_all(dir).ok();
}
