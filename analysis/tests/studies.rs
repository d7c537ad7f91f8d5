//! Runs the `sprl analyze` studies into a temporary directory and checks that they write
//! their figures and data and that their headline numbers are the ones the thesis reports
//! (or, where it differs, the ones documented in docs/analysis.md).

use std::path::PathBuf;

use sprl_analysis::studies::*;

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("sprl-analysis-{}-{name}", std::process::id()))
}

fn check_files(report: &StudyReport, expected: &[&str]) {
    for name in expected {
        let path = report
            .files
            .iter()
            .find(|f| f.file_name().is_some_and(|n| n == *name))
            .unwrap_or_else(|| panic!("{name} not written"));
        let bytes = std::fs::read(path).expect("file readable");
        assert!(!bytes.is_empty(), "{name} is empty");
        if name.ends_with(".png") {
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        }
    }
}

#[test]
fn homotopy_study_reproduces_the_failure_and_the_trace() {
    let dir = temp("homotopy");
    let r = run_continuation(ContinuationProblem::Homotopy, &dir).unwrap();
    check_files(
        &r,
        &["homotopy.png", "homotopy.svg", "summary.json", "naive.csv"],
    );
    let s = &r.summary;
    assert_eq!(s["newton_from_grid"]["h"]["converged"], 0);
    assert!(s["newton_from_grid"]["f"]["fraction"].as_f64().unwrap() > 0.9);
    let failed = s["naive"]["failed_at_lambda"].as_f64().unwrap();
    assert!((0.45..0.65).contains(&failed));
    for t in s["algorithm_1"]["traces"].as_array().unwrap() {
        assert!(t["interpolation_error"].as_f64().unwrap().abs() < 1e-6);
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn predator_prey_study_finds_the_thesis_crossings() {
    let dir = temp("pp");
    let r = run_continuation(ContinuationProblem::PredatorPrey, &dir).unwrap();
    check_files(
        &r,
        &["predator_prey.png", "summary.json", "trace_from_1.00_0.csv"],
    );
    let mut found: Vec<f64> =
        r.summary["crossings_of_branch_from_1_0_in_lambda_x0_projection_homotopy_lambda"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
    found.sort_by(f64::total_cmp);
    assert_eq!(found.len(), 2, "{found:?}");
    assert!(
        (found[0] - 0.18).abs() < 0.01 && (found[1] - 0.4).abs() < 0.01,
        "{found:?}"
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn quartic_study_matches_the_thesis() {
    let dir = temp("quartic");
    let r = run_sensitivity(SensitivityProblem::Quartic, &dir).unwrap();
    check_files(
        &r,
        &[
            "quartic.png",
            "quartic.svg",
            "quartic_naive.csv",
            "summary.json",
        ],
    );
    assert_eq!(r.summary["naive"]["failed_at_c"].as_f64(), Some(0.61));
    assert_eq!(
        r.summary["sensitivity_predictor"]["last_solved_c"].as_f64(),
        Some(0.5)
    );
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn bisimulation_study_detours_around_the_hill() {
    let dir = temp("bisim");
    let r = run_bisimulation(&BisimulationSettings::default(), &dir).unwrap();
    check_files(
        &r,
        &[
            "metrics.png",
            "gridworlds.png",
            "context_path.png",
            "d_lb.csv",
            "summary.json",
        ],
    );
    let m = &r.summary["metrics"];
    assert_eq!(m["d_LB_02_13"].as_f64(), Some(0.0));
    assert!(m["d_B_02_13"].as_f64().unwrap() > 0.0);
    assert_eq!(m["value_bound_3_10_holds"], true);
    let path = r.summary["context_path"]["d_mdp_shortest"]
        .as_array()
        .unwrap();
    assert!(
        !path.iter().any(|p| p == &serde_json::json!([2, 2])),
        "path crosses the hill top"
    );
    assert!(
        r.summary["context_path"]["d_mdp_cost"].as_f64().unwrap()
            < r.summary["context_path"]["d_mdp_linear_cost"]
                .as_f64()
                .unwrap()
    );
    std::fs::remove_dir_all(dir).ok();
}
