//! Reading an FMU: the archive is unpacked with `zip`, `modelDescription.xml`
//! read with a tolerant parser (`roxmltree`: the `fmi` crate's schema 0.8
//! rejects common attributes such as `unit`) into every variable and
//! capability flag, and the contact points and body monitors mapped onto
//! variables (an explicit mapping, or vbi's naming convention).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use interfaces::MAX_CONTACTS;
use serde::Serialize;

use crate::params::{FmuParams, InputTiming, BODY_MONITORS};
use crate::slave::BuildError;

/// The vendor annotation type of vbi-exported FMUs (FMI 3.0 `<Annotation type=…>`).
pub const VBI_ANNOTATION: &str = "org.vbi.co-simulation";

/// How one contact point maps onto FMU variables.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ContactMap {
    pub(crate) elevation: u32,
    pub(crate) rate: Option<u32>,
    pub(crate) force: u32,
    pub(crate) x_offset_m: f64,
    pub(crate) y_m: f64,
    pub(crate) axle: u32,
    pub(crate) wheel: u32,
}

/// A variable's causality (FMI 3.0 `causality` attribute).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "camelCase")]
pub enum Causality {
    /// `parameter`.
    Parameter,
    /// `calculatedParameter`.
    CalculatedParameter,
    /// `structuralParameter`.
    StructuralParameter,
    /// `input`.
    Input,
    /// `output`.
    Output,
    /// `local` (the default).
    Local,
    /// `independent` (time).
    Independent,
}

impl Causality {
    fn parse(s: Option<&str>) -> Self {
        match s {
            Some("parameter") => Self::Parameter,
            Some("calculatedParameter") => Self::CalculatedParameter,
            Some("structuralParameter") => Self::StructuralParameter,
            Some("input") => Self::Input,
            Some("output") => Self::Output,
            Some("independent") => Self::Independent,
            _ => Self::Local,
        }
    }
}

/// One model variable.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Variable {
    /// Name.
    pub name: String,
    /// Value reference.
    pub value_reference: u32,
    /// Element name: `Float64`, `Int32`, `Boolean` …
    #[serde(rename = "type")]
    pub kind: String,
    /// Causality.
    pub causality: Causality,
    /// Variability as written (`continuous`, `fixed`, `tunable`, `discrete`, `constant`).
    pub variability: String,
    /// Start value as written.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
    /// Unit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub unit: Option<String>,
    /// Description.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
}

impl Variable {
    fn f64_start(&self) -> Option<f64> {
        (self.kind == "Float64")
            .then(|| {
                self.start
                    .as_deref()?
                    .split_whitespace()
                    .next()?
                    .parse()
                    .ok()
            })
            .flatten()
    }

    fn i32_start(&self) -> Option<i32> {
        (self.kind == "Int32")
            .then(|| {
                self.start
                    .as_deref()?
                    .split_whitespace()
                    .next()?
                    .parse()
                    .ok()
            })
            .flatten()
    }
}

/// The Co-Simulation capability flags vbi acts on (FMI 3.0 attributes of
/// `<CoSimulation>`; absent = false).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Capabilities {
    /// `canGetAndSetFMUState`: rollbacks for iterative coupling.
    pub can_get_and_set_fmu_state: bool,
    /// `canSerializeFMUState`.
    pub can_serialize_fmu_state: bool,
    /// `canBeInstantiatedOnlyOncePerProcess`.
    pub can_be_instantiated_only_once_per_process: bool,
    /// `canHandleVariableCommunicationStepSize`: the window may be halved.
    pub can_handle_variable_communication_step_size: bool,
    /// `needsExecutionTool`.
    pub needs_execution_tool: bool,
}

/// What the model description says.
#[derive(Clone, Debug, Serialize)]
pub struct Description {
    /// `fmiVersion`.
    pub fmi_version: String,
    /// `<CoSimulation modelIdentifier>`.
    pub model_identifier: String,
    /// `instantiationToken`.
    #[serde(skip)]
    pub token: String,
    /// `modelName`.
    pub model_name: String,
    /// `generationTool`, if given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub generation_tool: Option<String>,
    /// Capability flags.
    pub capabilities: Capabilities,
    /// The input timing the FMU declares in vbi's vendor annotation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub declared_input_timing: Option<InputTiming>,
    /// `<LogCategories>` names.
    pub log_categories: Vec<String>,
    /// Every variable, in document order.
    pub variables: Vec<Variable>,
    /// name → index into `variables`.
    #[serde(skip)]
    by_name: BTreeMap<String, usize>,
}

impl Description {
    /// The variable named `name`.
    #[must_use]
    pub fn var(&self, name: &str) -> Option<&Variable> {
        self.by_name.get(name).map(|&i| &self.variables[i])
    }

    /// Parameter names (causality = parameter), sorted.
    #[must_use]
    pub fn parameter_names(&self) -> Vec<String> {
        self.by_name
            .keys()
            .filter(|n| {
                self.var(n)
                    .is_some_and(|v| v.causality == Causality::Parameter)
            })
            .cloned()
            .collect()
    }
}

/// Parses `modelDescription.xml` (FMI 3.0). Tolerant of attributes vbi does
/// not use (`nominal`, vendor annotations of others …), strict about what it does.
pub fn parse_description(xml: &str, path: &Path) -> Result<Description, BuildError> {
    let bad = |m: String| BuildError::Fmu(format!("FMU `{}`: {m}", path.display()));
    let doc = roxmltree::Document::parse(xml)
        .map_err(|e| bad(format!("modelDescription.xml is not well-formed XML: {e}")))?;
    let root = doc.root_element();
    if root.tag_name().name() != "fmiModelDescription" {
        return Err(bad(format!(
            "modelDescription.xml: root element <{}>, expected <fmiModelDescription>",
            root.tag_name().name()
        )));
    }
    let version = root.attribute("fmiVersion").unwrap_or("");
    if !version.starts_with("3.") {
        return Err(bad(format!(
            "fmiVersion = \"{version}\"; vbi hosts FMI 3.0 Co-Simulation FMUs (export FMI 3.0 from the tool)"
        )));
    }
    let child = |name: &str| root.children().find(|n| n.has_tag_name(name));
    let cs = child("CoSimulation").ok_or_else(|| {
        bad("no <CoSimulation> element: vbi hosts FMI 3.0 Co-Simulation FMUs".into())
    })?;
    let model_identifier = cs
        .attribute("modelIdentifier")
        .ok_or_else(|| bad("<CoSimulation> has no modelIdentifier".into()))?
        .to_owned();
    let flag = |name: &str| matches!(cs.attribute(name), Some("true" | "1"));
    let capabilities = Capabilities {
        can_get_and_set_fmu_state: flag("canGetAndSetFMUState"),
        can_serialize_fmu_state: flag("canSerializeFMUState"),
        can_be_instantiated_only_once_per_process: flag("canBeInstantiatedOnlyOncePerProcess"),
        can_handle_variable_communication_step_size: flag("canHandleVariableCommunicationStepSize"),
        needs_execution_tool: flag("needsExecutionTool"),
    };
    let mut variables = Vec::new();
    let mut by_name = BTreeMap::new();
    if let Some(mv) = child("ModelVariables") {
        for v in mv.children().filter(roxmltree::Node::is_element) {
            let name = v
                .attribute("name")
                .ok_or_else(|| bad(format!("a <{}> variable has no name", v.tag_name().name())))?;
            let vr = v
                .attribute("valueReference")
                .and_then(|x| x.trim().parse::<u32>().ok())
                .ok_or_else(|| bad(format!("variable `{name}` has no valid valueReference")))?;
            let causality = Causality::parse(v.attribute("causality"));
            if by_name.insert(name.to_owned(), variables.len()).is_some() {
                return Err(bad(format!("variable name `{name}` appears twice")));
            }
            variables.push(Variable {
                name: name.to_owned(),
                value_reference: vr,
                kind: v.tag_name().name().to_owned(),
                causality,
                variability: v
                    .attribute("variability")
                    .unwrap_or(match causality {
                        Causality::Parameter | Causality::StructuralParameter => "fixed",
                        _ => "continuous",
                    })
                    .to_owned(),
                start: v.attribute("start").map(str::to_owned),
                unit: v.attribute("unit").map(str::to_owned),
                description: v.attribute("description").map(str::to_owned),
            });
        }
    }
    let declared_input_timing = child("Annotations").and_then(|a| {
        a.children()
            .filter(|n| n.has_tag_name("Annotation") && n.attribute("type") == Some(VBI_ANNOTATION))
            .flat_map(|n| n.descendants())
            .find(|n| n.has_tag_name("InputTiming"))
            .and_then(|n| match n.text().map(str::trim) {
                Some("end-of-step") => Some(InputTiming::EndOfStep),
                Some("start-of-step") => Some(InputTiming::StartOfStep),
                _ => None,
            })
    });
    let log_categories = child("LogCategories")
        .map(|c| {
            c.children()
                .filter(|n| n.has_tag_name("Category"))
                .filter_map(|n| n.attribute("name").map(str::to_owned))
                .collect()
        })
        .unwrap_or_default();
    Ok(Description {
        fmi_version: version.to_owned(),
        model_identifier,
        token: root
            .attribute("instantiationToken")
            .unwrap_or("")
            .to_owned(),
        model_name: root.attribute("modelName").unwrap_or("").to_owned(),
        generation_tool: root.attribute("generationTool").map(str::to_owned),
        capabilities,
        declared_input_timing,
        log_categories,
        variables,
        by_name,
    })
}

/// The variable `name` with causality `want`: its value reference.
fn var_of(
    d: &Description,
    name: &str,
    what: &str,
    want: Causality,
    path: &Path,
) -> Result<u32, BuildError> {
    let bad = |m: String| BuildError::Fmu(format!("FMU `{}`: {m}", path.display()));
    match d.var(name) {
        None => Err(bad(format!("has no variable `{name}` ({what})"))),
        Some(v) if v.causality == want && v.kind == "Float64" => Ok(v.value_reference),
        Some(v) if v.causality == want => Err(bad(format!(
            "variable `{name}` ({what}) is a {}, vbi exchanges Float64",
            v.kind
        ))),
        Some(v) => Err(bad(format!(
            "variable `{name}` ({what}) has causality {:?}; expected {want:?}",
            v.causality
        ))),
    }
}

/// Resolves the contact mapping: explicit `contacts`, or the naming convention.
pub(crate) fn contact_map(
    p: &FmuParams,
    d: &Description,
    path: &Path,
) -> Result<Vec<ContactMap>, BuildError> {
    let bad = |m: String| BuildError::Fmu(format!("FMU `{}`: {m}", path.display()));
    let var = |name: &str, what: &str, want: Causality| var_of(d, name, what, want, path);
    if !p.contacts.is_empty() {
        return p
            .contacts
            .iter()
            .enumerate()
            .map(|(i, c)| {
                Ok(ContactMap {
                    elevation: var(
                        &c.elevation,
                        &format!("vehicle.contacts[{i}].elevation"),
                        Causality::Input,
                    )?,
                    rate: match &c.elevation_rate {
                        Some(n) => Some(var(
                            n,
                            &format!("vehicle.contacts[{i}].elevation_rate"),
                            Causality::Input,
                        )?),
                        None => None,
                    },
                    force: var(
                        &c.force,
                        &format!("vehicle.contacts[{i}].force"),
                        Causality::Output,
                    )?,
                    x_offset_m: c.x_offset_m,
                    y_m: c.y_m,
                    axle: c.axle,
                    wheel: i as u32,
                })
            })
            .collect();
    }
    let mut out = Vec::new();
    for i in 0.. {
        let force = format!("force_{i}");
        if d.var(&force).is_none() {
            break;
        }
        let constant = |name: String| -> Result<f64, BuildError> {
            d.var(&name)
                .and_then(Variable::f64_start)
                .ok_or_else(|| bad(format!(
                    "has `{force}` but no Float64 `{name}` with a start value (naming convention: x_offset_<i>, y_<i>; or map the contacts with [[vehicle.contacts]])"
                )))
        };
        let int = |name: String, default: u32| {
            d.var(&name)
                .and_then(Variable::i32_start)
                .map_or(default, |x| x.max(0) as u32)
        };
        out.push(ContactMap {
            elevation: var(
                &format!("elevation_{i}"),
                "naming convention",
                Causality::Input,
            )?,
            rate: d
                .var(&format!("elevation_rate_{i}"))
                .filter(|v| v.causality == Causality::Input)
                .map(|v| v.value_reference),
            force: var(&force, "naming convention", Causality::Output)?,
            x_offset_m: constant(format!("x_offset_{i}"))?,
            y_m: constant(format!("y_{i}"))?,
            axle: int(format!("axle_{i}"), i as u32),
            wheel: int(format!("wheel_{i}"), i as u32),
        });
    }
    if out.is_empty() {
        return Err(bad(
            "has no contact outputs: expected force_0, force_1, … with elevation_<i> inputs (the naming convention), or map them with [[vehicle.contacts]]".into(),
        ));
    }
    if out.len() > MAX_CONTACTS {
        return Err(bad(format!(
            "{} contacts; at most {MAX_CONTACTS}",
            out.len()
        )));
    }
    Ok(out)
}

/// The body monitors the FMU reports: `(monitor name, value reference)`,
/// each from the explicit `monitors` mapping or under its own name; the
/// others are absent.
pub(crate) fn monitor_map(
    p: &FmuParams,
    d: &Description,
    path: &Path,
) -> Result<Vec<(&'static str, u32)>, BuildError> {
    let mut out = Vec::new();
    for m in BODY_MONITORS {
        let vr = match p.monitors.get(m) {
            Some(name) => Some(var_of(
                d,
                name,
                &format!("vehicle.monitors.{m}"),
                Causality::Output,
                path,
            )?),
            None => d
                .var(m)
                .filter(|v| v.causality == Causality::Output && v.kind == "Float64")
                .map(|v| v.value_reference),
        };
        if let Some(vr) = vr {
            out.push((m, vr));
        }
    }
    Ok(out)
}

/// An unpacked FMU: its directory, description and library path.
#[derive(Debug)]
pub(crate) struct Opened {
    pub(crate) dir: tempfile::TempDir,
    pub(crate) description: Description,
    pub(crate) library: PathBuf,
}

/// Reads the model description of an FMU without unpacking it (checking
/// that the archive has a binary for this platform).
pub fn read_description(path: &Path) -> Result<Description, BuildError> {
    let (zip, d) = read_archive(path)?;
    let rel = binary_path(&d, path)?;
    if zip.index_for_name(&rel.to_string_lossy()).is_none() {
        return Err(BuildError::Fmu(format!(
            "FMU `{}`: the archive has no binary for this platform: expected `{}`",
            path.display(),
            rel.display()
        )));
    }
    Ok(d)
}

/// `binaries/<platform>/<modelIdentifier><.so>` of this platform.
fn binary_path(d: &Description, path: &Path) -> Result<PathBuf, BuildError> {
    let platform = fmi::fmi3::platform_folder(std::env::consts::OS, std::env::consts::ARCH)
        .map_err(|e| BuildError::Fmu(format!("FMU `{}`: {e}", path.display())))?;
    Ok(Path::new("binaries").join(platform).join(format!(
        "{}{}",
        d.model_identifier,
        std::env::consts::DLL_SUFFIX
    )))
}

fn read_archive(path: &Path) -> Result<(zip::ZipArchive<std::fs::File>, Description), BuildError> {
    let bad = |m: String| BuildError::Fmu(format!("FMU `{}`: {m}", path.display()));
    let file = std::fs::File::open(path).map_err(|e| bad(format!("cannot open: {e}")))?;
    let mut zip =
        zip::ZipArchive::new(file).map_err(|e| bad(format!("not a zip archive ({e})")))?;
    let xml = {
        use std::io::Read as _;
        let mut f = zip
            .by_name("modelDescription.xml")
            .map_err(|_| bad("the archive has no modelDescription.xml".into()))?;
        let mut s = String::new();
        f.read_to_string(&mut s)
            .map_err(|e| bad(format!("modelDescription.xml: {e}")))?;
        s
    };
    let description = parse_description(&xml, path)?;
    Ok((zip, description))
}

/// Unpacks an FMU and reads its model description, checking what vbi needs.
pub(crate) fn open(path: &Path) -> Result<Opened, BuildError> {
    let bad = |m: String| BuildError::Fmu(format!("FMU `{}`: {m}", path.display()));
    let (mut zip, description) = read_archive(path)?;
    let dir = tempfile::Builder::new()
        .prefix("vbi-fmu-")
        .tempdir()
        .map_err(|e| bad(format!("cannot create a directory to unpack into: {e}")))?;
    zip.extract(dir.path())
        .map_err(|e| bad(format!("cannot unpack: {e}")))?;
    let rel = binary_path(&description, path)?;
    let library = dir.path().join(&rel);
    if !library.is_file() {
        return Err(bad(format!(
            "the archive has no binary for this platform: expected `{}`",
            rel.display()
        )));
    }
    Ok(Opened {
        dir,
        description,
        library,
    })
}
