//! Quantiles across seeds, per algorithm and iteration (`summary.csv`), and the final
//! quantiles per algorithm (`final.md`).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::error::{ExperimentError, Result};
use crate::layout::{self, FoundRun};
use crate::metrics::RunMetrics;
use crate::quantile::band;

/// The metrics summarised across seeds: the thesis' evaluation protocol (`eval_*`, on
/// contexts of the target distribution), the training success rate and the entropy of the
/// context distribution (fig. 5.4).
pub const SUMMARISED: [&str; 4] = [
    "eval_success",
    "eval_reward",
    "success_rate",
    "context_entropy",
];

/// The success level whose first crossing is reported (NOTES: "first update with success > 0.5").
pub const SOLVED_LEVEL: f64 = 0.5;

/// The 10/50/90 % quantiles of one metric at one iteration, and how many seeds gave a value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// Quantiles 10 %, 50 %, 90 %.
    pub q: [f64; 3],
    /// Number of seeds with a value.
    pub seeds: usize,
}

/// One algorithm's quantiles over iterations.
#[derive(Debug, Clone, PartialEq)]
pub struct AlgorithmSummary {
    /// The algorithm.
    pub algorithm: String,
    /// Number of finished runs summarised.
    pub runs: usize,
    /// Their seeds.
    pub seeds: Vec<u64>,
    /// Per iteration, per metric of [`SUMMARISED`], the band (None where no seed has a value).
    pub iterations: Vec<(usize, [Option<Band>; 4])>,
    /// Final quantiles (see [`FinalStats`]).
    pub last: FinalStats,
}

/// The numbers a results table reports per algorithm.
#[derive(Debug, Clone, PartialEq)]
pub struct FinalStats {
    /// The last iteration with an evaluation in every run.
    pub iteration: Option<usize>,
    /// Target success of the final distributions, across seeds.
    pub eval_success: Option<Band>,
    /// Target reward of the final distributions, across seeds.
    pub eval_reward: Option<Band>,
    /// Training success rate of the last iteration, across seeds.
    pub success_rate: Option<Band>,
    /// First iteration whose target success exceeds [`SOLVED_LEVEL`], across the seeds
    /// that reached it.
    pub first_solved: Option<Band>,
    /// How many seeds reached [`SOLVED_LEVEL`] at some iteration.
    pub solved_seeds: usize,
}

/// The summary of an experiment: every algorithm found, finished runs only.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Per algorithm, sorted by name.
    pub algorithms: Vec<AlgorithmSummary>,
}

impl Summary {
    /// Summarises the finished runs under `out` (unfinished ones are ignored).
    pub fn of_experiment(out: &Path) -> Result<Summary> {
        let runs = layout::find_runs(out)?;
        let mut by_alg: BTreeMap<String, Vec<(u64, RunMetrics)>> = BTreeMap::new();
        for FoundRun {
            algorithm,
            seed,
            dir,
            finished,
        } in runs
        {
            if finished {
                let m = RunMetrics::read(&dir.join(layout::METRICS_FILE))?;
                by_alg.entry(algorithm).or_default().push((seed, m));
            }
        }
        Ok(Summary {
            algorithms: by_alg
                .into_iter()
                .map(|(alg, runs)| summarise(&alg, &runs))
                .collect(),
        })
    }

    /// The algorithm named `name`.
    pub fn algorithm(&self, name: &str) -> Option<&AlgorithmSummary> {
        self.algorithms.iter().find(|a| a.algorithm == name)
    }

    /// The text of `summary.csv`: header `algorithm,iteration,seeds,` then `<metric>_q10,
    /// <metric>_q50,<metric>_q90` for each metric of [`SUMMARISED`]; empty cells where no
    /// seed has a value. `seeds` counts the runs with a row at that iteration.
    pub fn to_csv(&self) -> String {
        let mut out = String::from("algorithm,iteration,seeds");
        for m in SUMMARISED {
            for q in ["q10", "q50", "q90"] {
                let _ = write!(out, ",{m}_{q}");
            }
        }
        out.push('\n');
        for alg in &self.algorithms {
            for (it, bands) in &alg.iterations {
                let seeds = bands.iter().flatten().map(|b| b.seeds).max().unwrap_or(0);
                let _ = write!(out, "{},{it},{seeds}", alg.algorithm);
                for b in bands {
                    match b {
                        Some(b) => {
                            for q in b.q {
                                let _ = write!(out, ",{q}");
                            }
                        }
                        None => out.push_str(",,,"),
                    }
                }
                out.push('\n');
            }
        }
        out
    }

    /// Writes `summary.csv` and `final.md` into `out`.
    pub fn write(&self, out: &Path) -> Result<()> {
        let path = out.join(layout::SUMMARY_FILE);
        std::fs::write(&path, self.to_csv()).map_err(ExperimentError::io(&path))?;
        let path = out.join(layout::FINAL_TABLE_FILE);
        std::fs::write(&path, self.final_table()).map_err(ExperimentError::io(&path))?;
        Ok(())
    }

    /// The final quantiles per algorithm as a Markdown table.
    pub fn final_table(&self) -> String {
        let mut t = String::from(
            "| algorithm | seeds | iteration | target success, median [10 %, 90 %] | target reward | training success (last iteration) | first iteration with target success > 0.5 |\n|---|---|---|---|---|---|---|\n",
        );
        for a in &self.algorithms {
            let f = &a.last;
            let solved = match f.first_solved {
                Some(b) => format!(
                    "{} ({} of {} seeds)",
                    fmt_band(Some(b), 0),
                    f.solved_seeds,
                    a.runs
                ),
                None => "never".to_string(),
            };
            let _ = writeln!(
                t,
                "| {} | {} | {} | {} | {} | {} | {} |",
                a.algorithm,
                a.runs,
                f.iteration.map_or("-".to_string(), |i| i.to_string()),
                fmt_band(f.eval_success, 2),
                fmt_band(f.eval_reward, 1),
                fmt_band(f.success_rate, 2),
                solved
            );
        }
        t
    }
}

/// `median [q10, q90]` with `digits` decimals, or `-`.
pub fn fmt_band(b: Option<Band>, digits: usize) -> String {
    match b {
        Some(b) => format!(
            "{:.d$} [{:.d$}, {:.d$}]",
            b.q[1],
            b.q[0],
            b.q[2],
            d = digits
        ),
        None => "-".to_string(),
    }
}

fn band_of(values: &[f64]) -> Option<Band> {
    band(values).map(|q| Band {
        q,
        seeds: values.len(),
    })
}

/// Summarises the runs of one algorithm.
pub fn summarise(algorithm: &str, runs: &[(u64, RunMetrics)]) -> AlgorithmSummary {
    let mut per_iteration: BTreeMap<usize, [Vec<f64>; 4]> = BTreeMap::new();
    for (_, m) in runs {
        for (k, name) in SUMMARISED.iter().enumerate() {
            for (it, v) in m.series(name) {
                per_iteration.entry(it).or_default()[k].push(v);
            }
        }
        for it in m.iterations() {
            per_iteration.entry(it).or_default();
        }
    }
    let iterations: Vec<(usize, [Option<Band>; 4])> = per_iteration
        .iter()
        .map(|(it, vals)| (*it, [0, 1, 2, 3].map(|k| band_of(&vals[k]))))
        .collect();

    // The last iteration evaluated in every run.
    let last_eval = per_iteration
        .iter()
        .rev()
        .find(|(_, v)| v[0].len() == runs.len() && !runs.is_empty())
        .map(|(it, _)| *it);
    let at = |it: Option<usize>, name: &str| -> Option<Band> {
        let it = it?;
        let vals: Vec<f64> = runs.iter().filter_map(|(_, m)| m.value(name, it)).collect();
        band_of(&vals)
    };
    let last_training = per_iteration
        .iter()
        .rev()
        .find(|(_, v)| v[2].len() == runs.len() && !runs.is_empty())
        .map(|(it, _)| *it);
    let firsts: Vec<f64> = runs
        .iter()
        .filter_map(|(_, m)| {
            m.series("eval_success")
                .into_iter()
                .find(|(_, v)| *v > SOLVED_LEVEL)
                .map(|(it, _)| it as f64)
        })
        .collect();
    AlgorithmSummary {
        algorithm: algorithm.to_string(),
        runs: runs.len(),
        seeds: runs.iter().map(|(s, _)| *s).collect(),
        last: FinalStats {
            iteration: last_eval,
            eval_success: at(last_eval, "eval_success"),
            eval_reward: at(last_eval, "eval_reward"),
            success_rate: at(last_training, "success_rate"),
            solved_seeds: firsts.len(),
            first_solved: band_of(&firsts),
        },
        iterations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::SCALAR_COLUMNS;

    /// A one-dimensional-context metrics file with the given eval_success per iteration.
    fn metrics(success: &[Option<f64>]) -> RunMetrics {
        let mut text: Vec<String> = SCALAR_COLUMNS.iter().map(|s| s.to_string()).collect();
        text.extend(["context_mean_0".into(), "context_cov_0_0".into()]);
        let mut s = text.join(",") + "\n";
        for (i, v) in success.iter().enumerate() {
            let e = v.map_or(String::new(), |v| v.to_string());
            let r = v.map_or(String::new(), |v| (100.0 * v).to_string());
            s += &format!(
                "{i},0,1,1,0,{},{r},{e},,0,{},0,1\n",
                i as f64 / 10.0,
                2.0 - i as f64
            );
        }
        RunMetrics::parse(Path::new("m.csv"), &s).expect("valid")
    }

    #[test]
    fn quantiles_per_iteration_and_final_stats() {
        let runs = vec![
            (1, metrics(&[Some(0.0), None, Some(0.2), Some(0.6)])),
            (2, metrics(&[Some(0.0), None, Some(0.6), Some(0.8)])),
            (3, metrics(&[Some(0.0), None, Some(0.4), Some(1.0)])),
        ];
        let s = summarise("sprl", &runs);
        assert_eq!(s.runs, 3);
        assert_eq!(s.iterations.len(), 4);
        // Iteration 1: no evaluation, training success 0.1 in every run.
        assert_eq!(s.iterations[1].1[0], None);
        assert_eq!(s.iterations[1].1[2].map(|b| b.q), Some([0.1, 0.1, 0.1]));
        // Iteration 2: sorted [0.2, 0.4, 0.6], h = 2 p: q10 = 0.24, q50 = 0.4, q90 = 0.56.
        let b = s.iterations[2].1[0].expect("evaluated");
        for (got, want) in b.q.iter().zip([0.24, 0.4, 0.56]) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        assert_eq!(s.last.iteration, Some(3));
        let f = s.last.eval_success.expect("final");
        assert!((f.q[1] - 0.8).abs() < 1e-12);
        // First iteration above 0.5: seed 1 at 3, seed 2 at 2, seed 3 at 3.
        assert_eq!(s.last.solved_seeds, 3);
        assert_eq!(s.last.first_solved.map(|b| b.q[1]), Some(3.0));
        // Entropy column (2 - i) is summarised too.
        assert_eq!(s.iterations[3].1[3].map(|b| b.q), Some([-1.0, -1.0, -1.0]));
        let csv = Summary {
            algorithms: vec![s],
        }
        .to_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 5);
        assert!(lines[0].starts_with("algorithm,iteration,seeds,eval_success_q10"));
        assert!(lines[2].starts_with("sprl,1,3,,,,"), "{}", lines[2]);
    }

    #[test]
    fn a_run_that_never_solves_is_counted() {
        let runs = vec![
            (1, metrics(&[Some(0.0), Some(0.0)])),
            (2, metrics(&[Some(0.0), Some(0.9)])),
        ];
        let s = summarise("creps", &runs);
        assert_eq!(s.last.solved_seeds, 1);
        let table = Summary {
            algorithms: vec![s],
        }
        .final_table();
        assert!(table.contains("(1 of 2 seeds)"), "{table}");
    }
}
