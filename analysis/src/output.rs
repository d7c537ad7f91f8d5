//! Writing the numbers behind the figures: small CSV and JSON files.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::AnalysisError;

/// Creates `dir` and writes `name` with `contents` into it.
pub fn write_file(dir: &Path, name: &str, contents: &str) -> Result<PathBuf, AnalysisError> {
    std::fs::create_dir_all(dir).map_err(|source| AnalysisError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let path = dir.join(name);
    std::fs::write(&path, contents).map_err(|source| AnalysisError::Io {
        path: path.clone(),
        source,
    })?;
    Ok(path)
}

/// A CSV with a header and numeric rows (full precision).
pub fn csv(header: &[&str], rows: impl IntoIterator<Item = Vec<f64>>) -> String {
    let mut s = header.join(",");
    s.push('\n');
    for row in rows {
        let cells: Vec<String> = row.iter().map(|v| format!("{v:e}")).collect();
        let _ = writeln!(s, "{}", cells.join(","));
    }
    s
}

/// Pretty JSON of a value.
pub fn json(value: &serde_json::Value) -> String {
    let mut s =
        serde_json::to_string_pretty(value).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    s.push('\n');
    s
}
