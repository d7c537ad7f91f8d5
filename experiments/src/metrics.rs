//! Reading the `metrics.csv` a training run writes.
//!
//! Header: `iteration,alpha,eta_p,eta_mu,mean_reward,success_rate,eval_reward,eval_success,
//! greedy_success,kl_to_target,context_entropy,context_mean_0..{d-1},context_cov_0_0..`.
//! Row `i` holds the statistics of the samples drawn from the distributions of iteration `i`,
//! the multipliers of update `i`, and (`eval_*`, `context_*`) the distributions after update
//! `i`. Empty cells (evaluation skipped on that iteration) are read as missing. Further
//! columns after the context covariance (diagnostics of the update) are read too.

use std::path::{Path, PathBuf};

use crate::error::{ExperimentError, Result};

/// The scalar columns every `metrics.csv` has, in order.
pub const SCALAR_COLUMNS: [&str; 11] = [
    "iteration",
    "alpha",
    "eta_p",
    "eta_mu",
    "mean_reward",
    "success_rate",
    "eval_reward",
    "eval_success",
    "greedy_success",
    "kl_to_target",
    "context_entropy",
];

/// The per-iteration metrics of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunMetrics {
    /// The file read.
    pub path: PathBuf,
    /// Column names, as in the header.
    pub columns: Vec<String>,
    /// One entry per row: the cells, `None` where empty.
    pub rows: Vec<Vec<Option<f64>>>,
    /// Dimension `d` of the context (number of `context_mean_*` columns).
    pub context_dim: usize,
}

impl RunMetrics {
    /// Reads and validates `path` (a `metrics.csv`).
    pub fn read(path: &Path) -> Result<RunMetrics> {
        let text = std::fs::read_to_string(path).map_err(ExperimentError::io(path))?;
        RunMetrics::parse(path, &text)
    }

    /// Parses the text of a `metrics.csv`; `path` only names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<RunMetrics> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .from_reader(text.as_bytes());
        let columns: Vec<String> = reader
            .headers()
            .map_err(|e| ExperimentError::format(path, format!("header: {e}")))?
            .iter()
            .map(|s| s.trim().to_string())
            .collect();
        for (i, name) in SCALAR_COLUMNS.iter().enumerate() {
            if columns.get(i).map(String::as_str) != Some(*name) {
                return Err(ExperimentError::format(
                    path,
                    format!(
                        "column {} of the header is {:?}, expected {name:?}",
                        i + 1,
                        columns.get(i).map(String::as_str).unwrap_or("")
                    ),
                ));
            }
        }
        let context_dim = columns
            .iter()
            .filter(|c| c.starts_with("context_mean_"))
            .count();
        let mut expected: Vec<String> = SCALAR_COLUMNS.iter().map(|s| s.to_string()).collect();
        expected.extend((0..context_dim).map(|k| format!("context_mean_{k}")));
        for r in 0..context_dim {
            for c in 0..context_dim {
                expected.push(format!("context_cov_{r}_{c}"));
            }
        }
        if columns.len() < expected.len() || columns[..expected.len()] != expected[..] {
            return Err(ExperimentError::format(
                path,
                format!(
                    "for a {context_dim}-dimensional context the header must start with {}",
                    expected.join(",")
                ),
            ));
        }
        let mut rows = Vec::new();
        for (line, record) in reader.records().enumerate() {
            let line = line + 2;
            let record =
                record.map_err(|e| ExperimentError::format(path, format!("line {line}: {e}")))?;
            if record.len() != columns.len() {
                return Err(ExperimentError::format(
                    path,
                    format!(
                        "line {line} has {} cells, the header {}",
                        record.len(),
                        columns.len()
                    ),
                ));
            }
            let mut row = Vec::with_capacity(columns.len());
            for (cell, name) in record.iter().zip(&columns) {
                let cell = cell.trim();
                if cell.is_empty() {
                    row.push(None);
                } else {
                    let v: f64 = cell.parse().map_err(|_| {
                        ExperimentError::format(
                            path,
                            format!("line {line}, column {name}: {cell:?} is not a number"),
                        )
                    })?;
                    row.push(Some(v));
                }
            }
            if row[0].is_none() {
                return Err(ExperimentError::format(
                    path,
                    format!("line {line}: the iteration is empty"),
                ));
            }
            rows.push(row);
        }
        Ok(RunMetrics {
            path: path.to_path_buf(),
            columns,
            rows,
            context_dim,
        })
    }

    /// Index of column `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// The iteration numbers, one per row.
    pub fn iterations(&self) -> Vec<usize> {
        self.rows
            .iter()
            .map(|r| r[0].map_or(0, |v| v as usize))
            .collect()
    }

    /// Column `name` as (iteration, value) pairs, skipping empty cells.
    pub fn series(&self, name: &str) -> Vec<(usize, f64)> {
        let Some(k) = self.index(name) else {
            return Vec::new();
        };
        self.iterations()
            .into_iter()
            .zip(&self.rows)
            .filter_map(|(it, row)| row[k].map(|v| (it, v)))
            .collect()
    }

    /// The value of column `name` at iteration `iteration`, if that row and cell exist.
    pub fn value(&self, name: &str, iteration: usize) -> Option<f64> {
        let k = self.index(name)?;
        let row = self.row_of(iteration)?;
        self.rows[row][k]
    }

    /// The row holding `iteration`.
    pub fn row_of(&self, iteration: usize) -> Option<usize> {
        self.rows
            .iter()
            .position(|r| r[0].is_some_and(|v| v as usize == iteration))
    }

    /// The context distribution after update `iteration`: mean (`d`) and covariance
    /// (`d x d`, row-major), if every cell is present.
    pub fn context_gaussian(&self, iteration: usize) -> Option<(Vec<f64>, Vec<f64>)> {
        let row = &self.rows[self.row_of(iteration)?];
        let start = SCALAR_COLUMNS.len();
        let d = self.context_dim;
        let mean: Option<Vec<f64>> = row[start..start + d].iter().copied().collect();
        let cov: Option<Vec<f64>> = row[start + d..start + d + d * d].iter().copied().collect();
        Some((mean?, cov?))
    }

    /// The last iteration in the file.
    pub fn last_iteration(&self) -> Option<usize> {
        self.iterations().last().copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(d: usize) -> String {
        let mut h: Vec<String> = SCALAR_COLUMNS.iter().map(|s| s.to_string()).collect();
        h.extend((0..d).map(|k| format!("context_mean_{k}")));
        for r in 0..d {
            for c in 0..d {
                h.push(format!("context_cov_{r}_{c}"));
            }
        }
        h.join(",")
    }

    #[test]
    fn reads_rows_with_empty_evaluation_cells() {
        let text = format!(
            "{}\n0,0,1,2,3.5,0.1,,,,4,1.2,0.5,0.25,7,0,0,0.003\n1,0,1,2,4,0.2,5,0.3,0.4,3,1.1,0.4,0.2,6,0.1,0.1,0.002\n",
            header(2)
        );
        let m = RunMetrics::parse(Path::new("m.csv"), &text).expect("valid");
        assert_eq!(m.context_dim, 2);
        assert_eq!(m.iterations(), vec![0, 1]);
        assert_eq!(m.series("eval_success"), vec![(1, 0.3)]);
        assert_eq!(m.value("eval_success", 0), None);
        assert_eq!(m.value("success_rate", 1), Some(0.2));
        let (mean, cov) = m.context_gaussian(1).expect("present");
        assert_eq!(mean, vec![0.4, 0.2]);
        assert_eq!(cov, vec![6.0, 0.1, 0.1, 0.002]);
    }

    #[test]
    fn rejects_wrong_header_and_bad_cells() {
        let bad = "iteration,alpha\n0,1\n";
        let e = RunMetrics::parse(Path::new("m.csv"), bad).unwrap_err();
        assert!(e.to_string().contains("eta_p"), "{e}");
        let text = format!("{}\n0,0,1,2,x,0.1,,,,4,1.2,0.5,7\n", header(1));
        let e = RunMetrics::parse(Path::new("m.csv"), &text).unwrap_err();
        assert!(e.to_string().contains("mean_reward"), "{e}");
        let missing_cov = format!("{},context_mean_1\n", header(1));
        assert!(RunMetrics::parse(Path::new("m.csv"), &missing_cov).is_err());
        let extra = format!(
            "{},dual_value\n0,0,1,2,3,0.1,,,,4,1.2,0.5,7,-3.5\n",
            header(1)
        );
        let m = RunMetrics::parse(Path::new("m.csv"), &extra).expect("extra columns allowed");
        assert_eq!(m.value("dual_value", 0), Some(-3.5));
    }
}
