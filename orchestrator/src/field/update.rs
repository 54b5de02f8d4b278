//! Simple model updating: scale factors of named scenario keys fitted to
//! measured targets (the first frequency, static peaks) by least squares.
//!
//! The unknowns are `θⱼ = ln cⱼ`, the logarithms of the scale factors of
//! the keys (positive factors, relative steps); the residuals are relative,
//! `rᵢ = (modelᵢ(c) − measuredᵢ) / |measuredᵢ|`. Levenberg–Marquardt with a
//! forward-difference Jacobian (step 10⁻⁴ in θ) minimises `Σ rᵢ²`. The
//! factors' uncertainty is the targets' uncertainty propagated through the
//! linearised fit, `Cov θ = (JᵀJ)⁻¹ Jᵀ Σ J (JᵀJ)⁻¹` with `Σ` the targets'
//! relative variances.
//!
//! A key is a dotted path into the scenario as loaded (`--set` overrides
//! applied): `bridge.flexural_rigidity`, or with array elements
//! `bridge.grillage.girders[*].section.e_pa` (every element) or `…[2]…` (one).
//! The scaled values go back into the scenario as `--set` overrides, so they
//! are checked like the file.

use serde::Serialize;
use serde_json::Value;

use super::FieldError;

/// One measured target.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Target {
    /// What it is (e.g. `f1`, `G1 static peak`).
    pub name: String,
    /// Measured value (SI).
    pub measured: f64,
    /// Its standard uncertainty (SI).
    pub measured_std: f64,
    /// The model before updating.
    pub initial: f64,
    /// The updated model.
    pub fitted: f64,
    /// `(initial − measured) / |measured|`.
    pub residual_initial: f64,
    /// `(fitted − measured) / |measured|`.
    pub residual_fitted: f64,
}

/// The result of an update.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct UpdateResult {
    /// The keys fitted.
    pub keys: Vec<String>,
    /// Fitted scale factor of each key.
    pub factors: Vec<f64>,
    /// 95 % bound of each factor (±), from the targets' uncertainty.
    pub factor_bounds: Vec<f64>,
    /// The targets, before and after.
    pub targets: Vec<Target>,
    /// Root of the mean squared relative residual, before and after.
    pub rms_residual_initial: f64,
    /// After.
    pub rms_residual_fitted: f64,
    /// Levenberg–Marquardt iterations.
    pub iterations: usize,
    /// Model evaluations.
    pub evaluations: usize,
    /// The overrides that make the updated scenario.
    pub overrides: Vec<String>,
}

/// One segment of a key path.
#[derive(Clone, Debug, PartialEq)]
enum Seg {
    Key(String),
    Index(Option<usize>),
}

fn parse_key(key: &str) -> Result<Vec<Seg>, String> {
    let mut out = Vec::new();
    for part in key.split('.') {
        let (name, rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if name.is_empty() {
            return Err(format!("`{key}`: empty name in the dotted path"));
        }
        out.push(Seg::Key(name.to_owned()));
        let mut r = rest;
        while !r.is_empty() {
            let close = r
                .find(']')
                .filter(|_| r.starts_with('['))
                .ok_or_else(|| format!("`{key}`: expected `[i]` or `[*]`"))?;
            let inner = &r[1..close];
            out.push(Seg::Index(if inner == "*" {
                None
            } else {
                Some(
                    inner
                        .parse()
                        .map_err(|_| format!("`{key}`: `[{inner}]` is not an index or `*`"))?,
                )
            }));
            r = &r[close + 1..];
        }
    }
    Ok(out)
}

/// Multiplies every number the path reaches by `factor`; returns how many.
fn scale_at(node: &mut Value, path: &[Seg], factor: f64) -> usize {
    match path.split_first() {
        None => match node.as_f64() {
            Some(v) => {
                *node = Value::from(v * factor);
                1
            }
            None => 0,
        },
        Some((Seg::Key(k), rest)) => node
            .as_object_mut()
            .and_then(|o| o.get_mut(k))
            .map_or(0, |n| scale_at(n, rest, factor)),
        Some((Seg::Index(i), rest)) => match node.as_array_mut() {
            Some(a) => match i {
                Some(i) => a.get_mut(*i).map_or(0, |n| scale_at(n, rest, factor)),
                None => a.iter_mut().map(|n| scale_at(n, rest, factor)).sum(),
            },
            None => 0,
        },
    }
}

fn get<'a>(node: &'a Value, path: &[Seg]) -> Option<&'a Value> {
    match path.split_first() {
        None => Some(node),
        Some((Seg::Key(k), rest)) => get(node.get(k)?, rest),
        Some((Seg::Index(i), rest)) => get(node.get(i.unwrap_or(0))?, rest),
    }
}

/// A JSON value as a TOML inline value (for a `--set` override).
#[must_use]
pub fn toml_inline(v: &Value) -> String {
    match v {
        Value::Null => "\"\"".into(),
        Value::Bool(b) => b.to_string(),
        Value::Number(n) => {
            if n.is_i64() || n.is_u64() {
                n.to_string()
            } else {
                let f = n.as_f64().unwrap_or(0.0);
                let s = format!("{f:?}");
                if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
                    s
                } else {
                    format!("{s}.0")
                }
            }
        }
        Value::String(s) => serde_json::to_string(s).expect("a string serialises"),
        Value::Array(a) => format!(
            "[{}]",
            a.iter().map(toml_inline).collect::<Vec<_>>().join(", ")
        ),
        Value::Object(o) => format!(
            "{{{}}}",
            o.iter()
                .map(|(k, v)| format!(
                    "{} = {}",
                    serde_json::to_string(k).expect("a key serialises"),
                    toml_inline(v)
                ))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Scaled keys → `--set` overrides. `raw` is the scenario tree as written
/// (with the user's overrides); `understood` the tree with defaults filled
/// in (a scalar default may be scaled; an array must be in `raw`).
pub fn overrides(
    raw: &Value,
    understood: &Value,
    keys: &[String],
    factors: &[f64],
) -> Result<Vec<String>, FieldError> {
    let mut tree = raw.clone();
    let mut roots: Vec<Vec<Seg>> = Vec::new();
    for (key, &c) in keys.iter().zip(factors) {
        let path = parse_key(key).map_err(|e| FieldError::Unusable(format!("--fit {e}")))?;
        // The override replaces the value at the path up to the first index.
        let cut = path
            .iter()
            .position(|s| matches!(s, Seg::Index(_)))
            .unwrap_or(path.len());
        let root = path[..cut].to_vec();
        if get(&tree, &path).is_none() {
            // a default: take it from the understood tree (scalars only)
            let v = get(understood, &path).and_then(Value::as_f64).ok_or_else(|| {
                FieldError::Unusable(format!(
                    "--fit `{key}`: no number at this key in the scenario (give the key in the scenario file or with --set)"
                ))
            })?;
            if cut < path.len() {
                return Err(FieldError::Unusable(format!(
                    "--fit `{key}`: the array is not written in the scenario; give it there to scale its elements"
                )));
            }
            let mut node = &mut tree;
            for s in &path[..path.len() - 1] {
                let Seg::Key(k) = s else { unreachable!() };
                node = node
                    .as_object_mut()
                    .expect("object on the path")
                    .entry(k.clone())
                    .or_insert_with(|| Value::Object(serde_json::Map::new()));
            }
            if let Some(Seg::Key(k)) = path.last() {
                node.as_object_mut()
                    .expect("object")
                    .insert(k.clone(), Value::from(v));
            }
        }
        if scale_at(&mut tree, &path, c) == 0 {
            return Err(FieldError::Unusable(format!(
                "--fit `{key}`: no number at this key in the scenario"
            )));
        }
        if !roots.contains(&root) {
            roots.push(root);
        }
    }
    Ok(roots
        .iter()
        .map(|root| {
            let name: Vec<String> = root
                .iter()
                .map(|s| match s {
                    Seg::Key(k) => k.clone(),
                    Seg::Index(_) => unreachable!("roots end before an index"),
                })
                .collect();
            format!(
                "{}={}",
                name.join("."),
                toml_inline(get(&tree, root).expect("scaled path exists"))
            )
        })
        .collect())
}

/// Solves `A x = b` for a small dense symmetric positive system (Cholesky
/// would do; Gaussian elimination with pivoting is as short).
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() < 1e-300 {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        for r in c + 1..n {
            let f = a[r][c] / a[c][c];
            for k in c..n {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|k| a[r][k] * x[k]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    Some(x)
}

/// Fits scale factors of `keys` so that `model(factors)` matches the
/// targets `(name, measured, std)` in the least-squares sense.
pub fn fit(
    keys: &[String],
    targets: &[(String, f64, f64)],
    mut model: impl FnMut(&[f64]) -> Result<Vec<f64>, FieldError>,
) -> Result<UpdateResult, FieldError> {
    let p = keys.len();
    let m = targets.len();
    if p == 0 {
        return Err(FieldError::Unusable("no key to fit".into()));
    }
    if let Some(t) = targets
        .iter()
        .find(|t| !(t.1.is_finite() && t.1 != 0.0 && t.2.is_finite()))
    {
        return Err(FieldError::Unusable(format!(
            "target `{}` = {} ± {}: a finite non-zero measured value is needed",
            t.0, t.1, t.2
        )));
    }
    if m < p {
        return Err(FieldError::Unusable(format!(
            "{p} keys to fit but only {m} measured targets ({}): the fit is underdetermined",
            targets
                .iter()
                .map(|t| t.0.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    let mut evaluations = 0;
    let mut eval = |theta: &[f64]| -> Result<Vec<f64>, FieldError> {
        evaluations += 1;
        let c: Vec<f64> = theta.iter().map(|t| t.exp()).collect();
        model(&c)
    };
    let resid = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .zip(targets)
            .map(|(v, t)| (v - t.1) / t.1.abs())
            .collect()
    };
    let cost = |r: &[f64]| r.iter().map(|x| x * x).sum::<f64>();
    let mut theta = vec![0.0; p];
    let v0 = eval(&theta)?;
    let initial = v0.clone();
    let mut r = resid(&v0);
    let mut f = cost(&r);
    let mut lambda = 1e-3;
    let h = 1e-4;
    let mut iterations = 0;
    let mut jac = vec![vec![0.0; p]; m];
    let mut fitted = v0;
    for _ in 0..30 {
        iterations += 1;
        for j in 0..p {
            let mut th = theta.clone();
            th[j] += h;
            let rj = resid(&eval(&th)?);
            for i in 0..m {
                jac[i][j] = (rj[i] - r[i]) / h;
            }
        }
        let jtj: Vec<Vec<f64>> = (0..p)
            .map(|a| {
                (0..p)
                    .map(|b| (0..m).map(|i| jac[i][a] * jac[i][b]).sum())
                    .collect()
            })
            .collect();
        let jtr: Vec<f64> = (0..p)
            .map(|a| -(0..m).map(|i| jac[i][a] * r[i]).sum::<f64>())
            .collect();
        let mut improved = false;
        for _ in 0..10 {
            let mut a = jtj.clone();
            for k in 0..p {
                a[k][k] *= 1.0 + lambda;
                a[k][k] += 1e-12;
            }
            let Some(step) = solve(a, jtr.clone()) else {
                break;
            };
            let th: Vec<f64> = theta.iter().zip(&step).map(|(t, s)| t + s).collect();
            let v = eval(&th)?;
            let rn = resid(&v);
            let fnew = cost(&rn);
            if fnew < f {
                let small = step.iter().all(|s| s.abs() < 1e-9);
                theta = th;
                r = rn;
                fitted = v;
                let rel = (f - fnew) / f.max(1e-300);
                f = fnew;
                lambda = (lambda / 10.0).max(1e-9);
                improved = true;
                if small || rel < 1e-12 {
                    return finish(
                        keys,
                        targets,
                        &theta,
                        &jac,
                        initial,
                        fitted,
                        iterations,
                        evaluations,
                    );
                }
                break;
            }
            lambda *= 10.0;
        }
        if !improved || f < 1e-24 {
            break;
        }
    }
    finish(
        keys,
        targets,
        &theta,
        &jac,
        initial,
        fitted,
        iterations,
        evaluations,
    )
}

fn finish(
    keys: &[String],
    targets: &[(String, f64, f64)],
    theta: &[f64],
    jac: &[Vec<f64>],
    initial: Vec<f64>,
    fitted: Vec<f64>,
    iterations: usize,
    evaluations: usize,
) -> Result<UpdateResult, FieldError> {
    let p = keys.len();
    let m = targets.len();
    // Cov θ = (JᵀJ)⁻¹ Jᵀ Σ J (JᵀJ)⁻¹, Σ = diag((σᵢ/|measᵢ|)²).
    let jtj: Vec<Vec<f64>> = (0..p)
        .map(|a| {
            (0..p)
                .map(|b| (0..m).map(|i| jac[i][a] * jac[i][b]).sum())
                .collect()
        })
        .collect();
    let mut inv = vec![vec![0.0; p]; p];
    for c in 0..p {
        let mut e = vec![0.0; p];
        e[c] = 1.0;
        if let Some(x) = solve(jtj.clone(), e) {
            for r in 0..p {
                inv[r][c] = x[r];
            }
        }
    }
    let sig: Vec<f64> = targets.iter().map(|t| (t.2 / t.1.abs()).powi(2)).collect();
    let mid: Vec<Vec<f64>> = (0..p)
        .map(|a| {
            (0..p)
                .map(|b| (0..m).map(|i| jac[i][a] * sig[i] * jac[i][b]).sum())
                .collect()
        })
        .collect();
    let factors: Vec<f64> = theta.iter().map(|t| t.exp()).collect();
    let factor_bounds = (0..p)
        .map(|j| {
            let var: f64 = (0..p)
                .map(|a| {
                    (0..p)
                        .map(|b| inv[j][a] * mid[a][b] * inv[b][j])
                        .sum::<f64>()
                })
                .sum();
            1.96 * var.max(0.0).sqrt() * factors[j]
        })
        .collect();
    let rel = |v: f64, t: &(String, f64, f64)| (v - t.1) / t.1.abs();
    let targets: Vec<Target> = targets
        .iter()
        .zip(initial.iter().zip(&fitted))
        .map(|(t, (&i, &f))| Target {
            name: t.0.clone(),
            measured: t.1,
            measured_std: t.2,
            initial: i,
            fitted: f,
            residual_initial: rel(i, t),
            residual_fitted: rel(f, t),
        })
        .collect();
    let rms = |f: &dyn Fn(&Target) -> f64| {
        (targets.iter().map(|t| f(t).powi(2)).sum::<f64>() / targets.len() as f64).sqrt()
    };
    Ok(UpdateResult {
        keys: keys.to_vec(),
        rms_residual_initial: rms(&|t| t.residual_initial),
        rms_residual_fitted: rms(&|t| t.residual_fitted),
        factors,
        factor_bounds,
        targets,
        iterations,
        evaluations,
        overrides: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_the_scales_of_a_beam_law() {
        // f ∝ √(EI/m), static ∝ 1/EI: truth EI × 0.9, m × 1.1.
        let (ei, m) = (0.9, 1.1);
        let f = |c: &[f64]| vec![5.0 * (c[0] / c[1]).sqrt(), 2e-3 / c[0], 1e-3 / c[0]];
        let truth = f(&[ei, m]);
        let targets: Vec<(String, f64, f64)> = ["f1", "s1", "s2"]
            .iter()
            .zip(&truth)
            .map(|(n, &v)| ((*n).to_owned(), v, 0.001 * v))
            .collect();
        let r = fit(&["a.ei".into(), "a.m".into()], &targets, |c| Ok(f(c))).unwrap();
        assert!(
            (r.factors[0] - ei).abs() < 1e-6 && (r.factors[1] - m).abs() < 1e-6,
            "{r:?}"
        );
        assert!(r.rms_residual_fitted < 1e-8);
        // 0.1 % targets → factor bounds of the order of 0.1–0.3 %
        assert!(
            r.factor_bounds.iter().all(|b| *b > 1e-4 && *b < 1e-2),
            "{:?}",
            r.factor_bounds
        );
    }

    #[test]
    fn overrides_scale_scalars_and_array_elements() {
        let raw: Value = serde_json::json!({
            "bridge": {"flexural_rigidity": 2.0e10, "grillage": {"girders": [
                {"offset_m": -1.0, "section": {"e_pa": 3.0e10}},
                {"offset_m": 1.0, "section": {"e_pa": 3.0e10}}]}}
        });
        let understood = serde_json::json!({"bridge": {"damping_ratio": 0.02}});
        let o = overrides(
            &raw,
            &understood,
            &[
                "bridge.flexural_rigidity".into(),
                "bridge.grillage.girders[*].section.e_pa".into(),
                "bridge.damping_ratio".into(),
            ],
            &[1.5, 2.0, 0.5],
        )
        .unwrap();
        assert_eq!(o[0], "bridge.flexural_rigidity=30000000000.0");
        assert!(o[1].starts_with("bridge.grillage.girders=[{"), "{}", o[1]);
        assert_eq!(o[1].matches("60000000000.0").count(), 2, "{}", o[1]);
        assert_eq!(o[2], "bridge.damping_ratio=0.01");
        let e = overrides(&raw, &understood, &["bridge.nothing".into()], &[2.0]).unwrap_err();
        assert!(e.to_string().contains("bridge.nothing"), "{e}");
    }
}
