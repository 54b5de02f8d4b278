//! FMUs outside a coupled run: what any FMI 3.0 FMU offers and how vbi would
//! map it (`vbi fmu info`), and a standalone simulation on a table of inputs
//! (`vbi fmu simulate`).

use std::collections::BTreeMap;
use std::path::Path;

use interfaces::SlaveError;
use serde::Serialize;

use super::binding::{status, Loaded};
use super::description::{
    contact_map, monitor_map, open, read_description, Causality, Description,
};
use crate::params::{FmuParams, InputTiming};
use crate::slave::BuildError;

/// How vbi would host an FMU: the contacts, monitors and input timing of a
/// mapping (a `[vehicle] model = "fmu"` table, or the naming convention).
#[derive(Clone, Debug, Serialize)]
pub struct MappingCheck {
    /// `mapping` (from `[[vehicle.contacts]]`) or `naming convention`.
    pub source: String,
    /// Per contact: `(x offset m, y m, axle)`.
    pub contacts: Vec<(f64, f64, u32)>,
    /// The body monitors found (by name; the others are absent).
    pub monitors: Vec<String>,
    /// The input timing that would be used, and why.
    pub input_timing: InputTiming,
    /// `scenario`, `declared by the FMU` or `FMI default`.
    pub input_timing_source: String,
    /// What does not map (empty: the FMU can be hosted as mapped).
    pub problems: Vec<String>,
}

/// What `vbi fmu info` reports about an FMU.
#[derive(Clone, Debug, Serialize)]
pub struct FmuSummary {
    /// The model description: version, capabilities, every variable.
    #[serde(flatten)]
    pub description: Description,
    /// Parameters (causality = parameter), sorted.
    pub parameters: Vec<String>,
    /// How vbi would map it.
    pub mapping: MappingCheck,
}

/// The `[vehicle]` table as FMU parameters (`model = "fmu"` required; its
/// `fmu` path is replaced by `path`).
fn params_of(path: &Path, table: Option<&serde_json::Value>) -> Result<FmuParams, BuildError> {
    let Some(t) = table else {
        return Ok(FmuParams {
            fmu: path.display().to_string(),
            parameters: BTreeMap::new(),
            contacts: Vec::new(),
            monitors: BTreeMap::new(),
            input_timing: None,
            logging: true,
        });
    };
    let model: crate::params::VehicleModel =
        interfaces::validation::parse_table("vehicle", Some(t))
            .map_err(|e| BuildError::Invalid(vec![e]))?;
    match model {
        crate::params::VehicleModel::Fmu(mut p) => {
            p.fmu = path.display().to_string();
            Ok(p)
        }
        other => Err(BuildError::Fmu(format!(
            "the scenario's vehicle is `{}`, not an FMU mapping (model = \"fmu\")",
            other.name()
        ))),
    }
}

/// Reads any FMI 3.0 FMU's description and checks how vbi would map it,
/// with the mapping of a `[vehicle] model = "fmu"` table if given.
pub fn summary(path: &Path, vehicle: Option<&serde_json::Value>) -> Result<FmuSummary, BuildError> {
    let d = read_description(path)?;
    let p = params_of(path, vehicle)?;
    let mut problems = Vec::new();
    let contacts = match contact_map(&p, &d, path) {
        Ok(c) => c.iter().map(|c| (c.x_offset_m, c.y_m, c.axle)).collect(),
        Err(e) => {
            problems.push(e.to_string());
            Vec::new()
        }
    };
    let monitors = match monitor_map(&p, &d, path) {
        Ok(m) => m.iter().map(|m| m.0.to_owned()).collect(),
        Err(e) => {
            problems.push(e.to_string());
            Vec::new()
        }
    };
    for name in p.parameters.keys() {
        match d.var(name) {
            Some(v) if v.causality == Causality::Parameter => {}
            Some(v) => problems.push(format!(
                "`{name}` (vehicle.parameters) has causality {:?}, not parameter",
                v.causality
            )),
            None => problems.push(format!("no parameter `{name}` (vehicle.parameters)")),
        }
    }
    let (input_timing, input_timing_source) = match (p.input_timing, d.declared_input_timing) {
        (Some(t), _) => (t, "scenario"),
        (None, Some(t)) => (t, "declared by the FMU"),
        (None, None) => (InputTiming::StartOfStep, "FMI default"),
    };
    Ok(FmuSummary {
        parameters: d.parameter_names(),
        mapping: MappingCheck {
            source: if p.contacts.is_empty() {
                "naming convention".into()
            } else {
                "mapping".into()
            },
            contacts,
            monitors,
            input_timing,
            input_timing_source: input_timing_source.into(),
            problems,
        },
        description: d,
    })
}

/// The force outputs of a mapping (the default outputs of `vbi fmu simulate`).
pub fn mapped_forces(
    path: &Path,
    vehicle: Option<&serde_json::Value>,
) -> Result<Vec<String>, BuildError> {
    let d = read_description(path)?;
    let p = params_of(path, vehicle)?;
    if !p.contacts.is_empty() {
        return Ok(p.contacts.iter().map(|c| c.force.clone()).collect());
    }
    let n = contact_map(&p, &d, path)?.len();
    Ok((0..n).map(|i| format!("force_{i}")).collect())
}

/// A standalone run of an FMU on a table of inputs, in the order FMPy's
/// `simulate_fmu` uses for FMI 3.0 Co-Simulation: instantiate, parameters,
/// `fmi3EnterInitializationMode(t₀)` (inputs at their start values), inputs of
/// row 0, `fmi3ExitInitializationMode`, then per row `k`: inputs of row `k`,
/// `fmi3DoStep(t_k, t_{k+1} − t_k)`, read the outputs at `t_{k+1}`.
///
/// `inputs` names FMU input variables; each row of `table` is `[t, u…]`.
/// `parameters` (name → value) are set after instantiation; with a
/// `[vehicle]` table, its `parameters` are set first. Returns rows `[t, y…]`
/// with the outputs read at every row time.
pub fn simulate_standalone(
    path: &Path,
    vehicle: Option<&serde_json::Value>,
    parameters: &BTreeMap<String, f64>,
    inputs: &[String],
    outputs: &[String],
    table: &[Vec<f64>],
) -> Result<Vec<Vec<f64>>, BuildError> {
    let mapped = params_of(path, vehicle)?;
    let opened = open(path)?;
    let d = &opened.description;
    let vr = |name: &String| {
        d.var(name).map(|v| v.value_reference).ok_or_else(|| {
            BuildError::Fmu(format!("FMU `{}` has no variable `{name}`", path.display()))
        })
    };
    let in_vr: Vec<u32> = inputs.iter().map(vr).collect::<Result<_, _>>()?;
    let out_vr: Vec<u32> = outputs.iter().map(vr).collect::<Result<_, _>>()?;
    let fmu = Loaded::instantiate(&opened, "vbi-standalone", mapped.logging)?;
    let fail = |e: SlaveError| BuildError::Fmu(e.to_string());
    for (name, &v) in mapped.parameters.iter().chain(parameters) {
        match d.var(name) {
            Some(var) if var.causality == Causality::Parameter => {
                fmu.set(&[var.value_reference], &[v]).map_err(fail)?;
            }
            _ => {
                return Err(BuildError::Fmu(format!(
                    "FMU `{}` has no parameter `{name}`",
                    path.display()
                )))
            }
        }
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
