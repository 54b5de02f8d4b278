//! Statistics of a sweep's results: per cell (IM by deflection, by moment,
//! by the JTG test definition; code values exceeded; ISO 2631-1 ride
//! comfort), per axis value,
//! correlation of IM with numeric axes, and a polynomial response surface.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::spec::SweepFile;
use super::store::{read_points, read_results, PointRow, ResultRow, BRIDGE_METRIC, COMFORT_METRIC};
use super::SweepError;
use crate::codes::Provisions;
use crate::run;
use crate::scenario::Scenario;

/// Descriptive statistics of a sample.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Stats {
    /// Count.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub std: f64,
    /// Coefficient of variation std/mean.
    pub cov: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
}

impl Stats {
    /// Of finite values.
    #[must_use]
    pub fn of(v: &[f64]) -> Self {
        let v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
        let n = v.len();
        if n == 0 {
            return Self {
                n,
                mean: f64::NAN,
                std: f64::NAN,
                cov: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
            };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = if n > 1 {
            v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        Self {
            n,
            mean,
            std: var.sqrt(),
            cov: var.sqrt() / mean,
            min: v.iter().copied().fold(f64::INFINITY, f64::min),
            max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// Pearson correlation.
#[must_use]
pub fn correlation(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    sxy / (sxx * syy).sqrt()
}

/// A fitted response surface.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Regression {
    /// Terms as given.
    pub terms: Vec<String>,
    /// Coefficients, one per term.
    pub coefficients: Vec<f64>,
    /// Sum of squared errors.
    pub sse: f64,
    /// Coefficient of determination.
    pub r2: f64,
    /// Data points.
    pub n: usize,
}

/// Parses `r^2*v` into `[(r, 2), (v, 1)]`; `1` is the empty product.
fn parse_term(t: &str) -> Result<Vec<(String, i32)>, String> {
    if t.trim() == "1" {
        return Ok(Vec::new());
    }
    t.split('*')
        .map(|f| {
            let f = f.trim();
            match f.split_once('^') {
                Some((v, e)) => e
                    .trim()
                    .parse::<i32>()
                    .map(|e| (v.trim().to_owned(), e))
                    .map_err(|_| format!("bad exponent in `{t}`")),
                None => Ok((f.to_owned(), 1)),
            }
        })
        .collect()
}

/// Least-squares fit of `y ≈ Σ cₖ termₖ(vars)` (SVD, so rank-deficient designs are handled).
pub fn fit(
    terms: &[String],
    vars: &[BTreeMap<String, f64>],
    y: &[f64],
) -> Result<Regression, String> {
    let parsed: Vec<Vec<(String, i32)>> = terms
        .iter()
        .map(|t| parse_term(t))
        .collect::<Result<_, _>>()?;
    let n = y.len();
    let m = terms.len();
    if n < m.max(1) {
        return Err(format!(
            "{n} successful runs cannot fit {m} regression terms (need at least {m})"
        ));
    }
    let mut a = nalgebra::DMatrix::zeros(n, m);
    for (i, v) in vars.iter().enumerate() {
        for (k, t) in parsed.iter().enumerate() {
            let mut p = 1.0;
            for (name, e) in t {
                let x = v
                    .get(name)
                    .ok_or_else(|| format!("term `{}` uses unknown variable `{name}`", terms[k]))?;
                p *= x.powi(*e);
            }
            a[(i, k)] = p;
        }
    }
    let b = nalgebra::DVector::from_column_slice(y);
    let svd = a.clone().svd(true, true);
    let c = svd.solve(&b, 1e-12).map_err(|e| e.to_string())?;
    let r = &a * &c - &b;
    let sse = r.norm_squared();
    let mean = y.iter().sum::<f64>() / n as f64;
    let sst: f64 = y.iter().map(|v| (v - mean) * (v - mean)).sum();
    Ok(Regression {
        terms: terms.to_vec(),
        coefficients: c.iter().copied().collect(),
        sse,
        r2: 1.0 - sse / sst,
        n,
    })
}

/// Everything derived from `results.csv`.
#[derive(Clone, Debug, Serialize)]
pub struct Analysis {
    /// Axis keys.
    pub axes: Vec<String>,
    /// Runs used (status ok).
    pub runs: usize,
    /// Runs that failed.
    pub failed: usize,
    /// Per cell: axis values and IM statistics (deflection, moment, JTG test definition).
    pub cells: Vec<CellStats>,
    /// Per axis and value: IM (deflection) statistics.
    pub marginals: BTreeMap<String, Vec<(String, Stats)>>,
    /// Pearson correlation of IM with each numeric axis.
    pub correlations: BTreeMap<String, f64>,
    /// Code provisions for the base bridge and vehicle, if known.
    pub codes: Option<Provisions>,
    /// Response surface, if requested.
    pub regression: Option<Regression>,
    /// Per named output point (`points.csv`): its IM statistics over all
    /// runs, per axis value and per cell.
    pub points: Vec<PointStats>,
}

/// The impact-factor statistics of one named output point.
#[derive(Clone, Debug, Serialize)]
pub struct PointStats {
    /// Point name.
    pub point: String,
    /// Quantity.
    pub quantity: String,
    /// Over every successful run.
    pub im: Stats,
    /// Per axis and value.
    pub marginals: BTreeMap<String, Vec<(String, Stats)>>,
    /// Per cell, in cell order.
    pub cells: Vec<(usize, Stats)>,
}

/// Groups `xs` by `key`, in order of first appearance.
fn grouped<K: PartialEq + Clone>(items: impl Iterator<Item = (K, f64)>) -> Vec<(K, Stats)> {
    let mut groups: Vec<(K, Vec<f64>)> = Vec::new();
    for (k, x) in items {
        match groups.iter_mut().find(|(g, _)| *g == k) {
            Some(g) => g.1.push(x),
            None => groups.push((k, vec![x])),
        }
    }
    groups
        .into_iter()
        .map(|(k, xs)| (k, Stats::of(&xs)))
        .collect()
}

/// Statistics per point of the point rows of successful runs (`ok` keys).
fn point_stats(axes: &[String], rows: &[PointRow], ok: &[&ResultRow]) -> Vec<PointStats> {
    let keys: std::collections::HashSet<&str> = ok.iter().map(|r| r.key.as_str()).collect();
    let mut rows: Vec<&PointRow> = rows
        .iter()
        .filter(|p| keys.contains(p.key.as_str()))
        .collect();
    // Statistics must not depend on the order runs finished in.
    rows.sort_by_key(|p| (p.cell, p.sample));
    let mut names: Vec<(String, String)> = Vec::new();
    for p in &rows {
        let id = (p.point.clone(), p.quantity.clone());
        if !names.contains(&id) {
            names.push(id);
        }
    }
    names
        .into_iter()
        .map(|(point, quantity)| {
            let mine: Vec<&PointRow> = rows
                .iter()
                .copied()
                .filter(|p| p.point == point && p.quantity == quantity)
                .collect();
            let ims: Vec<f64> = mine.iter().map(|p| p.impact_factor).collect();
            let marginals = axes
                .iter()
                .enumerate()
                .map(|(ai, a)| {
                    (
                        a.clone(),
                        grouped(mine.iter().map(|p| (p.values[ai].clone(), p.impact_factor))),
                    )
                })
                .collect();
            PointStats {
                im: Stats::of(&ims),
                marginals,
                cells: grouped(mine.iter().map(|p| (p.cell, p.impact_factor))),
                point,
                quantity,
            }
        })
        .collect()
}

/// Statistics of one cell.
#[derive(Clone, Debug, Serialize)]
pub struct CellStats {
    /// Cell index.
    pub cell: usize,
    /// Axis values.
    pub values: Vec<String>,
    /// IM by deflection.
    pub im: Stats,
    /// IM by moment.
    pub im_moment: Stats,
    /// IM by the JTG/T J21-01 test definition.
    pub im_jtg_test: Stats,
    /// ISO 2631-1 comfort vector sum `a_v` at the driver's seat, m/s²
    /// (n = 0 where the vehicle reports no seat point).
    pub comfort_vector_sum_mps2: Stats,
    /// Codes whose value the mean deflection IM exceeds.
    pub exceeds: Vec<String>,
    /// The code provisions of this cell's bridge (its f₁ and first span, as
    /// the runs found them), which `exceeds` compares with.
    pub codes: Option<Provisions>,
}

fn numeric(v: &str) -> Option<f64> {
    v.trim_matches('"').parse::<f64>().ok()
}

/// Computes statistics, regression, plots and the report from `out/results.csv`.
pub fn analyse(out: &Path, sweep: Option<&SweepFile>, base: &Path) -> Result<Analysis, SweepError> {
    Ok(analyse_rows(out, sweep, base)?.0)
}

/// [`analyse`], and the successful rows in (cell, sample) order.
pub fn analyse_rows(
    out: &Path,
    sweep: Option<&SweepFile>,
    base: &Path,
) -> Result<(Analysis, Vec<ResultRow>), SweepError> {
    let (axes, rows) = read_results(&out.join("results.csv"))?;
    // Sorted by (cell, sample): statistics must not depend on the order runs finished in.
    let mut ok: Vec<&ResultRow> = rows.iter().filter(|r| r.status == "ok").collect();
    ok.sort_by_key(|r| (r.cell, r.sample));
    let codes = Scenario::load(base, &sweep.map(|s| s.set.clone()).unwrap_or_default())
        .ok()
        .and_then(|sc| {
            let (v, b) = run::describe_instantiated(&sc).ok()?;
            let span = b.supports_m.get(1)? - b.supports_m[0];
            Some(Provisions::new(
                *b.frequencies_hz.first()?,
                span,
                v.static_axle_loads_n.len(),
            ))
        });
    let mut by_cell: BTreeMap<usize, Vec<&ResultRow>> = BTreeMap::new();
    for r in &ok {
        by_cell.entry(r.cell).or_default().push(r);
    }
    let metric =
        |rs: &[&ResultRow], k: usize| -> Vec<f64> { rs.iter().map(|r| r.metrics[k]).collect() };
    let cells: Vec<CellStats> = by_cell
        .iter()
        .map(|(c, rs)| {
            let im = Stats::of(&metric(rs, 0));
            // The cell's own bridge (a `base` axis changes it), else the base's.
            let (f1, span, axles) = (
                rs[0].metrics[BRIDGE_METRIC],
                rs[0].metrics[BRIDGE_METRIC + 1],
                rs[0].metrics[BRIDGE_METRIC + 2],
            );
            let own = (f1.is_finite() && span.is_finite() && axles.is_finite())
                .then(|| Provisions::new(f1, span, axles as usize));
            let cell_codes = own.or_else(|| codes.clone());
            let exceeds = cell_codes
                .as_ref()
                .map(|p| {
                    p.design_values()
                        .into_iter()
                        .filter(|(_, v)| im.mean > *v)
                        .map(|(n, v)| format!("{n} ({v:.3})"))
                        .collect()
                })
                .unwrap_or_default();
            CellStats {
                cell: *c,
                values: rs[0].values.clone(),
                im,
                im_moment: Stats::of(&metric(rs, 1)),
                im_jtg_test: Stats::of(&metric(rs, 2)),
                comfort_vector_sum_mps2: Stats::of(&metric(rs, COMFORT_METRIC)),
                codes: cell_codes,
                exceeds,
            }
        })
        .collect();
    let mut marginals = BTreeMap::new();
    let mut correlations = BTreeMap::new();
    for (ai, a) in axes.iter().enumerate() {
        marginals.insert(
            a.clone(),
            grouped(ok.iter().map(|r| (r.values[ai].clone(), r.metrics[0]))),
        );
        let xs: Option<Vec<f64>> = ok.iter().map(|r| numeric(&r.values[ai])).collect();
        if let Some(xs) = xs {
            let ys: Vec<f64> = ok.iter().map(|r| r.metrics[0]).collect();
            if xs.len() > 2 {
                correlations.insert(a.clone(), correlation(&xs, &ys));
            }
        }
    }
    let regression = match sweep.and_then(|s| s.regression.as_ref()) {
        // Too few successful runs (e.g. all failed): no fit, and the sweep's
        // rows and statistics stand.
        Some(spec) if ok.len() < spec.terms.len().max(1) => {
            tracing::warn!(
                "regression skipped: {} successful runs for {} terms",
                ok.len(),
                spec.terms.len()
            );
            None
        }
        Some(spec) => {
            let mut vars = Vec::new();
            let mut y = Vec::new();
            for r in &ok {
                let mut m = BTreeMap::new();
                for (name, key) in &spec.variables {
                    let ai =
                        axes.iter()
                            .position(|a| a == key)
                            .ok_or_else(|| SweepError::File {
                                path: out.join("sweep.toml"),
                                message: format!(
                                    "regression variable `{name}` = `{key}` is not an axis"
                                ),
                            })?;
                    let x = numeric(&r.values[ai]).ok_or_else(|| SweepError::File {
                        path: out.join("sweep.toml"),
                        message: format!("regression variable `{name}` (axis `{key}`) has a non-numeric value {}", r.values[ai]),
                    })?;
                    m.insert(name.clone(), x);
                }
                vars.push(m);
                y.push(r.metrics[0]);
            }
            Some(
                fit(&spec.terms, &vars, &y).map_err(|message| SweepError::File {
                    path: out.join("sweep.toml"),
                    message,
                })?,
            )
        }
        None => None,
    };
    let points = point_stats(&axes, &read_points(&out.join("points.csv"))?, &ok);
    let analysis = Analysis {
        points,
        axes: axes.clone(),
        runs: ok.len(),
        failed: rows.len() - ok.len(),
        cells,
        marginals,
        correlations,
        codes,
        regression,
    };
    Ok((analysis, ok.into_iter().cloned().collect()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regression_recovers_an_exact_polynomial() {
        let terms: Vec<String> = ["1", "r", "v", "r^2", "r*v", "v^2", "r^2*v", "r*v^2", "v^3"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let c = [0.1, 2.0, -0.003, 5.0, 0.01, 1e-5, -0.2, 1e-4, -1e-7];
        let mut vars = Vec::new();
        let mut y = Vec::new();
        for r in [0.5, 1.0, 2.0, 4.0] {
            for v in [30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 120.0] {
                let f = c[0]
                    + c[1] * r
                    + c[2] * v
                    + c[3] * r * r
                    + c[4] * r * v
                    + c[5] * v * v
                    + c[6] * r * r * v
                    + c[7] * r * v * v
                    + c[8] * v * v * v;
                vars.push(BTreeMap::from([("r".to_string(), r), ("v".to_string(), v)]));
                y.push(f);
            }
        }
        let fit = fit(&terms, &vars, &y).unwrap();
        for (a, b) in fit.coefficients.iter().zip(c) {
            assert!((a - b).abs() <= 1e-6 * b.abs().max(1e-3), "{a} vs {b}");
        }
        assert!(fit.r2 > 1.0 - 1e-12);
        assert!(parse_term("r^x").is_err());
        // No rows (every run of the sweep failed), or fewer rows than terms:
        // an error that says so, not a panic or a minimum-norm guess.
        assert!(super::fit(&terms, &[], &[])
            .unwrap_err()
            .contains("0 successful runs"));
        assert!(super::fit(&terms, &vars[..8], &y[..8]).is_err());
        assert!(super::fit(&terms, &vars[..9], &y[..9]).is_ok());
    }

    #[test]
    fn statistics_and_correlation() {
        let s = Stats::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!((s.n, s.mean, s.min, s.max), (4, 2.5, 1.0, 4.0));
        assert!((s.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((correlation(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]) - 1.0).abs() < 1e-12);
        assert!((correlation(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
    }
}
