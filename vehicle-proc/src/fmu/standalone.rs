//! FMUs outside a coupled run: a standalone simulation on a table of inputs
//! (`vbi fmu simulate`) and a summary of what an FMU offers (`vbi fmu info`).

use std::path::Path;

use interfaces::SlaveError;

use super::binding::{status, Loaded};
use super::description::{contact_map, open, Causality};
use crate::params::FmuParams;
use crate::slave::BuildError;

/// A standalone run of an FMU on a table of inputs, in the order FMPy's
/// `simulate_fmu` uses for FMI 3.0 Co-Simulation: instantiate, parameters,
/// `fmi3EnterInitializationMode(t₀)` (inputs at their start values), inputs of
/// row 0, `fmi3ExitInitializationMode`, then per row `k`: inputs of row `k`,
/// `fmi3DoStep(t_k, t_{k+1} − t_k)`, read the outputs at `t_{k+1}`.
///
/// `inputs` names FMU input variables; each row of `table` is `[t, u…]`.
/// Returns `(output names, rows [t, y…])` with outputs read at every row time.
pub fn simulate_standalone(
    path: &Path,
    parameters: &std::collections::BTreeMap<String, f64>,
    inputs: &[String],
    outputs: &[String],
    table: &[Vec<f64>],
) -> Result<Vec<Vec<f64>>, BuildError> {
    let opened = open(path)?;
    let d = &opened.description;
    let vr = |name: &String| {
        d.vars.get(name).map(|v| v.0).ok_or_else(|| {
            BuildError::Fmu(format!("FMU `{}` has no variable `{name}`", path.display()))
        })
    };
    let in_vr: Vec<u32> = inputs.iter().map(vr).collect::<Result<_, _>>()?;
    let out_vr: Vec<u32> = outputs.iter().map(vr).collect::<Result<_, _>>()?;
    let fmu = Loaded::instantiate(&opened, "vbi-standalone")?;
    let fail = |e: SlaveError| BuildError::Fmu(e.to_string());
    for (name, &v) in parameters {
        fmu.set(&[vr(name)?], &[v]).map_err(fail)?;
    }
    let Some(first) = table.first() else {
        return Ok(Vec::new());
    };
    let read = |t: f64| -> Result<Vec<f64>, BuildError> {
        let mut y = vec![0.0; out_vr.len()];
        fmu.get(&out_vr, &mut y).map_err(fail)?;
        Ok(std::iter::once(t).chain(y).collect())
    };
    let _ = fmu.enter_initialization(first[0]).map_err(fail)?;
    fmu.set(&in_vr, &first[1..]).map_err(fail)?;
    // SAFETY: our instance.
    let s = unsafe { fmu.binding.fmi3ExitInitializationMode(fmu.instance) };
    let _ = status(s, "fmi3ExitInitializationMode").map_err(fail)?;
    let mut rows = vec![read(first[0])?];
    for w in table.windows(2) {
        let (t, t1) = (w[0][0], w[1][0]);
        fmu.set(&in_vr, &w[0][1..]).map_err(fail)?;
        let (mut e, mut term, mut early, mut last) = (false, false, false, 0.0);
        // SAFETY: our instance; output arguments live for the call.
        let s = unsafe {
            fmu.binding.fmi3DoStep(
                fmu.instance,
                t,
                t1 - t,
                false,
                &mut e,
                &mut term,
                &mut early,
                &mut last,
            )
        };
        let _ = status(s, "fmi3DoStep").map_err(fail)?;
        rows.push(read(t1)?);
    }
    Ok(rows)
}

/// What `vbi fmu info` reports about an FMU.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FmuSummary {
    /// `modelName`.
    pub model_name: String,
    /// `canGetAndSetFMUState`.
    pub can_get_and_set_fmu_state: bool,
    /// Contacts by the naming convention: (x offset, y), m.
    pub contacts: Vec<(f64, f64)>,
    /// Parameters (causality = parameter), sorted.
    pub parameters: Vec<String>,
}

/// Reads an FMU's description (naming-convention contacts).
pub fn summary(path: &Path) -> Result<FmuSummary, BuildError> {
    let o = open(path)?;
    let d = &o.description;
    let p = FmuParams {
        fmu: path.display().to_string(),
        parameters: Default::default(),
        contacts: Vec::new(),
    };
    let mut parameters: Vec<String> = d
        .vars
        .iter()
        .filter(|(_, v)| v.1 == Causality::Parameter)
        .map(|(k, _)| k.clone())
        .collect();
    parameters.sort();
    Ok(FmuSummary {
        model_name: d.model_name.clone(),
        can_get_and_set_fmu_state: d.can_state,
        contacts: contact_map(&p, d, path)?
            .iter()
            .map(|c| (c.x_offset_m, c.y_m))
            .collect(),
        parameters,
    })
}
