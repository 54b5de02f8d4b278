//! `vbi report DIR`: one self-contained `report.html` for a run directory
//! (`summary.json` + `history.csv`) or a sweep directory (`results.csv`),
//! readable offline — styles inline, every figure embedded as data, no
//! network. The figures are the [`crate::plot`] SVGs; the data are read from
//! the result files the way a reader reads them (history.csv by header name).
//!
//! * [`run`] — histories, static vs dynamic, road profile and PSD, coupling;
//! * [`sweep`] — IM against every axis per class with bands and the code
//!   provisions, histogram, response surface, table of cells;
//! * [`html`] — the page.

pub mod html;
pub mod run;
pub mod sweep;

use std::path::{Path, PathBuf};

/// Why a report could not be written.
#[derive(thiserror::Error, Debug)]
pub enum ReportError {
    /// Neither a run nor a sweep directory.
    #[error("{path}: {message}")]
    NotResults {
        /// The directory.
        path: PathBuf,
        /// What is missing.
        message: String,
    },
    /// A result file is malformed.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The sweep's results could not be analysed.
    #[error(transparent)]
    Sweep(#[from] crate::sweep::SweepError),
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ReportError + '_ {
    move |source| ReportError::Io {
        path: path.to_owned(),
        source,
    }
}

/// What a report was made of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A single crossing (`vbi run`).
    Run,
    /// A study (`vbi sweep`).
    Sweep,
}

/// A written report.
#[derive(Clone, Debug)]
pub struct Written {
    /// The HTML file.
    pub path: PathBuf,
    /// Run or sweep.
    pub kind: Kind,
    /// Ids of the figures in it (`fig-…`).
    pub figures: Vec<String>,
}

/// Writes the report of `dir` to `out` (default `dir/report.html`).
pub fn write_report(dir: &Path, out: Option<&Path>) -> Result<Written, ReportError> {
    let (kind, page) = if dir.join("summary.json").exists() && dir.join("history.csv").exists() {
        (Kind::Run, run::page(dir)?)
    } else if dir.join("results.csv").exists() {
        (Kind::Sweep, sweep::page(dir)?)
    } else {
        return Err(ReportError::NotResults {
            path: dir.to_owned(),
            message: "neither a run directory (summary.json and history.csv, from `vbi run`) nor a sweep directory (results.csv, from `vbi sweep`)".into(),
        });
    };
    let figures = page.figure_ids().to_vec();
    let path = out.map_or_else(|| dir.join("report.html"), Path::to_owned);
    std::fs::write(&path, page.finish()).map_err(io(&path))?;
    Ok(Written {
        path,
        kind,
        figures,
    })
}

/// A CSV file read by header name: every column as numbers (an empty or
/// non-numeric field is NaN).
#[derive(Clone, Debug, Default)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Columns, in header order.
    pub columns: Vec<Vec<f64>>,
}

impl Table {
    /// Reads a CSV with a header line (no quoted fields: history.csv).
    pub fn read(path: &Path) -> Result<Self, ReportError> {
        let text = std::fs::read_to_string(path).map_err(io(path))?;
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header: Vec<String> = lines
            .next()
            .ok_or_else(|| ReportError::Parse {
                path: path.to_owned(),
                message: "empty file".into(),
            })?
            .split(',')
            .map(|h| h.trim().to_owned())
            .collect();
        let mut columns = vec![Vec::new(); header.len()];
        for (k, l) in lines.enumerate() {
            let fields: Vec<&str> = l.split(',').collect();
            if fields.len() != header.len() {
                return Err(ReportError::Parse {
                    path: path.to_owned(),
                    message: format!(
                        "data row {} has {} fields, the header {}",
                        k + 1,
                        fields.len(),
                        header.len()
                    ),
                });
            }
            for (c, f) in columns.iter_mut().zip(fields) {
                c.push(f.trim().parse().unwrap_or(f64::NAN));
            }
        }
        Ok(Self { header, columns })
    }

    /// The column named `name`.
    #[must_use]
    pub fn col(&self, name: &str) -> Option<&[f64]> {
        self.header
            .iter()
            .position(|h| h == name)
            .map(|i| self.columns[i].as_slice())
    }

    /// Rows.
    #[must_use]
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }
}

/// A number for a table: 4 significant digits, scientific when tiny or huge.
#[must_use]
pub fn num(v: f64) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e6).contains(&a) {
        format!("{v:.3e}")
    } else {
        let digits = if a >= 100.0 {
            1
        } else if a >= 1.0 {
            3
        } else {
            4
        };
        format!("{v:.digits$}")
    }
}
