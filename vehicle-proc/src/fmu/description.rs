//! Reading an FMU: the archive is unpacked with `zip`, `modelDescription.xml`
//! read with a tolerant parser (`roxmltree`: the `fmi` crate's schema 0.8
//! rejects common attributes such as `unit`), and the contact points mapped
//! onto variables (an explicit `[[vehicle.contacts]]` mapping or vbi's naming
//! convention).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use interfaces::MAX_CONTACTS;

use crate::params::FmuParams;
use crate::slave::BuildError;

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
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Causality {
    Parameter,
    CalculatedParameter,
    StructuralParameter,
    Input,
    Output,
    Local,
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

/// What the model description says, reduced to what the host needs.
#[derive(Debug)]
pub(crate) struct Description {
    pub(crate) model_identifier: String,
    pub(crate) token: String,
    pub(crate) model_name: String,
    pub(crate) can_state: bool,
    /// name → (value reference, causality, Float64 start, Int32 start).
    pub(crate) vars: HashMap<String, (u32, Causality, Option<f64>, Option<i32>)>,
}

/// Parses `modelDescription.xml` (FMI 3.0). Tolerant of attributes vbi does
/// not use (`unit`, `nominal`, vendor annotations …), strict about what it does.
pub(crate) fn parse_description(xml: &str, path: &Path) -> Result<Description, BuildError> {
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
    let mut vars = HashMap::new();
    if let Some(mv) = child("ModelVariables") {
        for v in mv.children().filter(roxmltree::Node::is_element) {
            let name = v
                .attribute("name")
                .ok_or_else(|| bad(format!("a <{}> variable has no name", v.tag_name().name())))?;
            let vr = v
                .attribute("valueReference")
                .and_then(|x| x.trim().parse::<u32>().ok())
                .ok_or_else(|| bad(format!("variable `{name}` has no valid valueReference")))?;
            let start = v
                .attribute("start")
                .and_then(|x| x.split_whitespace().next());
            let (f, i) = match v.tag_name().name() {
                "Float64" => (start.and_then(|x| x.parse::<f64>().ok()), None),
                "Int32" => (None, start.and_then(|x| x.parse::<i32>().ok())),
                _ => (None, None),
            };
            vars.insert(
                name.to_owned(),
                (vr, Causality::parse(v.attribute("causality")), f, i),
            );
        }
    }
    Ok(Description {
        model_identifier,
        token: root
            .attribute("instantiationToken")
            .unwrap_or("")
            .to_owned(),
        model_name: root.attribute("modelName").unwrap_or("").to_owned(),
        can_state: cs.attribute("canGetAndSetFMUState") == Some("true"),
        vars,
    })
}

/// Resolves the contact mapping: explicit `contacts`, or the naming convention.
pub(crate) fn contact_map(
    p: &FmuParams,
    d: &Description,
    path: &Path,
) -> Result<Vec<ContactMap>, BuildError> {
    let bad = |m: String| BuildError::Fmu(format!("FMU `{}`: {m}", path.display()));
    let var = |name: &str, what: &str, want: Causality| -> Result<u32, BuildError> {
        match d.vars.get(name) {
            None => Err(bad(format!("has no variable `{name}` ({what})"))),
            Some((vr, c, _, _)) if *c == want => Ok(*vr),
            Some((_, c, _, _)) => Err(bad(format!(
                "variable `{name}` ({what}) has causality {c:?}; expected {want:?}"
            ))),
        }
    };
    if !p.contacts.is_empty() {
        return p
            .contacts
            .iter()
            .enumerate()
            .map(|(i, c)| {
                Ok(ContactMap {
                    elevation: var(
                        &c.elevation,
                        &format!("contacts[{i}].elevation"),
                        Causality::Input,
                    )?,
                    rate: match &c.elevation_rate {
                        Some(n) => Some(var(
                            n,
                            &format!("contacts[{i}].elevation_rate"),
                            Causality::Input,
                        )?),
                        None => None,
                    },
                    force: var(&c.force, &format!("contacts[{i}].force"), Causality::Output)?,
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
        if !d.vars.contains_key(&force) {
            break;
        }
        let constant = |name: String| -> Result<f64, BuildError> {
            d.vars
                .get(&name)
                .and_then(|v| v.2)
                .ok_or_else(|| bad(format!(
                    "has `{force}` but no Float64 `{name}` with a start value (naming convention: x_offset_<i>, y_<i>; or map the contacts with [[vehicle.contacts]])"
                )))
        };
        let int = |name: String, default: u32| {
            d.vars
                .get(&name)
                .and_then(|v| v.3)
                .map_or(default, |x| x.max(0) as u32)
        };
        out.push(ContactMap {
            elevation: var(
                &format!("elevation_{i}"),
                "naming convention",
                Causality::Input,
            )?,
            rate: d
                .vars
                .get(&format!("elevation_rate_{i}"))
                .filter(|v| v.1 == Causality::Input)
                .map(|v| v.0),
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

/// An unpacked FMU: its directory, description and library path.
#[derive(Debug)]
pub(crate) struct Opened {
    pub(crate) dir: tempfile::TempDir,
    pub(crate) description: Description,
    pub(crate) library: PathBuf,
}

/// Unpacks an FMU and reads its model description, checking what vbi needs.
pub(crate) fn open(path: &Path) -> Result<Opened, BuildError> {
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
    let dir = tempfile::Builder::new()
        .prefix("vbi-fmu-")
        .tempdir()
        .map_err(|e| bad(format!("cannot create a directory to unpack into: {e}")))?;
    zip.extract(dir.path())
        .map_err(|e| bad(format!("cannot unpack: {e}")))?;
    let platform = fmi::fmi3::platform_folder(std::env::consts::OS, std::env::consts::ARCH)
        .map_err(|e| bad(e.to_string()))?;
    let rel = Path::new("binaries").join(platform).join(format!(
        "{}{}",
        description.model_identifier,
        std::env::consts::DLL_SUFFIX
    ));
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
