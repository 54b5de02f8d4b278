//! [`FmuVehicle`]: an FMI 3.0 Co-Simulation FMU served as vbi's vehicle slave.
//!
//! The archive is unpacked with `zip` and `modelDescription.xml` read with a
//! tolerant parser (`roxmltree`: the `fmi` crate's schema 0.8 rejects common
//! attributes such as `unit`); the `fmi` crate loads the shared library (its
//! raw `Fmi3Binding`, FMI 3.0 C types) and the calls — including
//! `fmi3GetFMUState`/`fmi3SetFMUState`, which iterative coupling needs for
//! its rollbacks and which `fmi`'s safe wrapper does not offer — are made
//! here on the raw instance.
//!
//! The host owns the road profile and the kinematics: contact `i` is at
//! `x_front(t) + x_offset_i`, its surface is `r(x) − w` and the rate
//! `v r′(x) − ẇ_total`. Surfaces are pushed to the FMU for the time they
//! belong to: at `t₀` before `fmi3EnterInitializationMode` (the equilibrium
//! surface, deck unloaded), at the step's end before `fmi3DoStep`, and at the
//! current time before reading outputs.

use std::collections::HashMap;
use std::ffi::{c_char, c_void, CString};
use std::path::Path;

use std::path::PathBuf;

use fmi::fmi3::binding::{self as b, Fmi3Binding};
use interfaces::{
    Checkpoint, CoSimSlave, ContactLayout, ContactLoads, DeckResponse, FmuParams, InterfaceData,
    Lifecycle, SlaveError, SlaveState, StepOutcome, Ticks, VehicleConfig, VehicleInfo,
    VehicleModel, MAX_CONTACTS,
};

use crate::road::{build_road, Road};
use crate::slave::BuildError;

/// How one contact point maps onto FMU variables.
#[derive(Clone, Debug, PartialEq)]
struct ContactMap {
    elevation: u32,
    rate: Option<u32>,
    force: u32,
    x_offset_m: f64,
    y_m: f64,
    axle: u32,
    wheel: u32,
}

/// A variable's causality (FMI 3.0 `causality` attribute).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Causality {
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
struct Description {
    model_identifier: String,
    token: String,
    model_name: String,
    can_state: bool,
    /// name → (value reference, causality, Float64 start, Int32 start).
    vars: HashMap<String, (u32, Causality, Option<f64>, Option<i32>)>,
}

/// Parses `modelDescription.xml` (FMI 3.0). Tolerant of attributes vbi does
/// not use (`unit`, `nominal`, vendor annotations …), strict about what it does.
fn describe(xml: &str, path: &Path) -> Result<Description, BuildError> {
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
fn contact_map(p: &FmuParams, d: &Description, path: &Path) -> Result<Vec<ContactMap>, BuildError> {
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

fn status(s: b::fmi3Status, call: &str) -> Result<StepOutcome, SlaveError> {
    match s {
        b::fmi3Status_fmi3OK => Ok(StepOutcome::Ok),
        b::fmi3Status_fmi3Warning => Ok(StepOutcome::Warning(format!("{call}: fmi3Warning"))),
        b::fmi3Status_fmi3Discard => Err(SlaveError::Discard(format!("{call}: fmi3Discard"))),
        b::fmi3Status_fmi3Error => Err(SlaveError::Fatal(format!("{call}: fmi3Error"))),
        _ => Err(SlaveError::Fatal(format!("{call}: fmi3Fatal"))),
    }
}

/// Prints the FMU's log messages through `tracing`.
unsafe extern "C" fn log_message(
    _env: *mut c_void,
    status: b::fmi3Status,
    category: *const c_char,
    message: *const c_char,
) {
    let s = |p: *const c_char| {
        if p.is_null() {
            String::new()
        } else {
            // SAFETY: NUL-terminated strings from the FMU.
            unsafe { std::ffi::CStr::from_ptr(p) }
                .to_string_lossy()
                .into_owned()
        }
    };
    if status >= b::fmi3Status_fmi3Error {
        tracing::error!("FMU [{}] {}", s(category), s(message));
    } else {
        tracing::info!("FMU [{}] {}", s(category), s(message));
    }
}

/// The FMU's library and one instance of it.
struct Loaded {
    binding: Fmi3Binding,
    instance: b::fmi3Instance,
    state: b::fmi3FMUState,
}

impl std::fmt::Debug for Loaded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Loaded")
            .field("instance", &self.instance)
            .finish()
    }
}

impl Drop for Loaded {
    fn drop(&mut self) {
        // SAFETY: our instance and state, freed once.
        unsafe {
            if !self.state.is_null() {
                let _ = self
                    .binding
                    .fmi3FreeFMUState(self.instance, &mut self.state);
            }
            self.binding.fmi3FreeInstance(self.instance);
        }
    }
}

impl Loaded {
    fn instantiate(fmu: &Opened, name: &str) -> Result<Self, BuildError> {
        let d = &fmu.description;
        // SAFETY: loading the FMU's library runs its initialisers; that is what hosting an FMU means.
        let binding = unsafe { Fmi3Binding::new(&fmu.library) }
            .map_err(|e| BuildError::Fmu(format!("loading `{}`: {e}", fmu.library.display())))?;
        for (f, ok) in [
            (
                "fmi3InstantiateCoSimulation",
                binding.fmi3InstantiateCoSimulation.is_ok(),
            ),
            (
                "fmi3EnterInitializationMode",
                binding.fmi3EnterInitializationMode.is_ok(),
            ),
            (
                "fmi3ExitInitializationMode",
                binding.fmi3ExitInitializationMode.is_ok(),
            ),
            ("fmi3DoStep", binding.fmi3DoStep.is_ok()),
            ("fmi3SetFloat64", binding.fmi3SetFloat64.is_ok()),
            ("fmi3GetFloat64", binding.fmi3GetFloat64.is_ok()),
            ("fmi3FreeInstance", binding.fmi3FreeInstance.is_ok()),
        ] {
            if !ok {
                return Err(BuildError::Fmu(format!("the FMU's library lacks {f}")));
            }
        }
        if d.can_state
            && !(binding.fmi3GetFMUState.is_ok()
                && binding.fmi3SetFMUState.is_ok()
                && binding.fmi3FreeFMUState.is_ok())
        {
            return Err(BuildError::Fmu(
                "canGetAndSetFMUState = true, but the library lacks fmi3GetFMUState/fmi3SetFMUState/fmi3FreeFMUState".into(),
            ));
        }
        let c = |s: &str| CString::new(s).map_err(|_| BuildError::Fmu("NUL in a string".into()));
        let (name, token) = (c(name)?, c(&d.token)?);
        let mut res = fmu.dir.path().join("resources").display().to_string();
        res.push('/');
        let resources = c(&res)?;
        // SAFETY: valid C strings for the call; the callback has the FMI signature.
        let instance = unsafe {
            binding.fmi3InstantiateCoSimulation(
                name.as_ptr(),
                token.as_ptr(),
                resources.as_ptr(),
                false,
                false,
                false,
                false,
                std::ptr::null(),
                0,
                std::ptr::null_mut(),
                Some(log_message),
                None,
            )
        };
        if instance.is_null() {
            return Err(BuildError::Fmu(
                "fmi3InstantiateCoSimulation returned NULL (see the FMU's log above)".into(),
            ));
        }
        Ok(Self {
            binding,
            instance,
            state: std::ptr::null_mut(),
        })
    }

    fn set(&self, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError> {
        // SAFETY: arrays of equal length; our instance.
        let s = unsafe {
            self.binding.fmi3SetFloat64(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                values.as_ptr(),
                values.len(),
            )
        };
        status(s, "fmi3SetFloat64").map(drop)
    }

    fn get(&self, vrs: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
        // SAFETY: arrays of equal length; our instance.
        let s = unsafe {
            self.binding.fmi3GetFloat64(
                self.instance,
                vrs.as_ptr(),
                vrs.len(),
                values.as_mut_ptr(),
                values.len(),
            )
        };
        status(s, "fmi3GetFloat64").map(drop)
    }

    fn enter_initialization(&self, start: f64) -> Result<StepOutcome, SlaveError> {
        // SAFETY: our instance.
        let s = unsafe {
            self.binding
                .fmi3EnterInitializationMode(self.instance, false, 0.0, start, false, 0.0)
        };
        status(s, "fmi3EnterInitializationMode")
    }
}

/// An FMU vehicle driving at constant speed (`[vehicle] model = "fmu"`).
#[derive(Debug)]
pub struct FmuVehicle {
    info: VehicleInfo,
    lifecycle: Lifecycle,
    config: VehicleConfig,
    road: Box<dyn Road>,
    map: Vec<ContactMap>,
    body: Option<[u32; 3]>,
    roll: Option<u32>,
    force_vrs: Vec<u32>,
    forces: Vec<f64>,
    input_vrs: Vec<u32>,
    input_values: Vec<f64>,
    can_state: bool,
    fmu: Loaded,
    /// Keeps the unpacked archive alive while the library is loaded.
    _opened: Box<Opened>,
    deck: DeckResponse,
    tick: Ticks,
    checkpoint: Checkpoint<(Ticks, DeckResponse)>,
}

/// An unpacked FMU: its directory, description and library path.
#[derive(Debug)]
struct Opened {
    dir: tempfile::TempDir,
    description: Description,
    library: PathBuf,
}

/// Unpacks an FMU and reads its model description, checking what vbi needs.
fn open(path: &Path) -> Result<Opened, BuildError> {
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
    let description = describe(&xml, path)?;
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

/// Contact geometry `(x offset, y)` of an FMU vehicle and whether it can
/// save and restore its state (for scenario checks before a run).
pub fn fmu_contacts(p: &FmuParams) -> Result<(Vec<(f64, f64)>, bool), BuildError> {
    let path = Path::new(&p.fmu);
    let o = open(path)?;
    let d = &o.description;
    let c = contact_map(p, d, path)?
        .iter()
        .map(|c| (c.x_offset_m, c.y_m))
        .collect();
    Ok((c, d.can_state))
}

impl FmuVehicle {
    /// Loads and instantiates the FMU of `config.model` (`model = "fmu"`).
    pub fn new(config: &VehicleConfig) -> Result<Self, BuildError> {
        let VehicleModel::Fmu(p) = &config.model else {
            return Err(BuildError::Fmu(
                "FmuVehicle hosts `model = \"fmu\"` only".into(),
            ));
        };
        let errors = config.model.validate();
        if !errors.is_empty() {
            return Err(BuildError::Invalid(errors));
        }
        let path = Path::new(&p.fmu);
        let opened = open(path)?;
        let d = &opened.description;
        let map = contact_map(p, d, path)?;
        let mut params = (Vec::new(), Vec::new());
        for (name, &v) in &p.parameters {
            match d.vars.get(name) {
                Some((vr, Causality::Parameter, _, _)) => {
                    params.0.push(*vr);
                    params.1.push(v);
                }
                Some((_, c, _, _)) => {
                    return Err(BuildError::Fmu(format!(
                    "FMU `{}`: `{name}` (vehicle.parameters) has causality {c:?}, not parameter",
                    path.display()
                )))
                }
                None => {
                    return Err(BuildError::Fmu(format!(
                        "FMU `{}`: has no parameter `{name}` (vehicle.parameters)",
                        path.display()
                    )))
                }
            }
        }
        let body = ["body_displacement", "body_acceleration", "body_pitch"]
            .iter()
            .map(|n| d.vars.get(*n).map(|v| v.0))
            .collect::<Option<Vec<u32>>>()
            .map(|v| [v[0], v[1], v[2]]);
        let roll = d.vars.get("body_roll").map(|v| v.0);
        // Static loads: the forces on a flat, unloaded deck right after initialization.
        let static_loads = {
            let probe = Loaded::instantiate(&opened, "vbi-static-probe")?;
            let fail = |e: SlaveError| BuildError::Fmu(format!("static probe: {e}"));
            probe.set(&params.0, &params.1).map_err(fail)?;
            let _ = probe.enter_initialization(0.0).map_err(fail)?;
            let vrs: Vec<u32> = map.iter().map(|c| c.force).collect();
            let mut f = vec![0.0; vrs.len()];
            probe.get(&vrs, &mut f).map_err(fail)?;
            f
        };
        let fmu = Loaded::instantiate(&opened, "vbi-vehicle")?;
        fmu.set(&params.0, &params.1)
            .map_err(|e| BuildError::Fmu(format!("setting parameters: {e}")))?;
        let road = build_road(&config.road, config.path_m)?;
        let contacts: Vec<ContactLayout> = map
            .iter()
            .zip(&static_loads)
            .map(|(c, &f)| ContactLayout {
                wheel_id: c.wheel,
                axle: c.axle,
                offset_x_m: c.x_offset_m,
                y_m: c.y_m + config.lane_offset_m,
                static_load_n: f,
            })
            .collect();
        let axles = map.iter().map(|c| c.axle as usize + 1).max().unwrap_or(0);
        let mut axle_loads = vec![0.0; axles];
        for c in &contacts {
            axle_loads[c.axle as usize] += c.static_load_n;
        }
        let info = VehicleInfo {
            model: format!("fmu:{}", d.model_name),
            dof_names: Vec::new(),
            total_mass_kg: static_loads.iter().sum::<f64>() / config.gravity_mps2,
            static_axle_loads_n: axle_loads,
            wheelbase_m: contacts.iter().map(|c| -c.offset_x_m).fold(0.0, f64::max),
            contacts,
            frequencies_hz: Vec::new(),
            can_save_state: d.can_state,
        };
        let n = map.len();
        Ok(Self {
            info,
            lifecycle: Lifecycle::default(),
            config: config.clone(),
            road,
            body,
            roll,
            force_vrs: map.iter().map(|c| c.force).collect(),
            forces: vec![0.0; n],
            input_vrs: Vec::with_capacity(2 * n),
            input_values: Vec::with_capacity(2 * n),
            can_state: d.can_state,
            fmu,
            _opened: Box::new(opened),
            deck: DeckResponse {
                count: n as u32,
                ..DeckResponse::default()
            },
            tick: Ticks::ZERO,
            checkpoint: Checkpoint::default(),
            map,
        })
    }

    fn front_axle_x(&self, tick: Ticks) -> f64 {
        self.config.front_axle_start_m + self.config.speed_mps * tick.as_seconds()
    }

    /// Pushes the surface under every contact at `tick` (with the current deck).
    fn push_surface(&mut self, tick: Ticks, with_deck: bool) -> Result<(), SlaveError> {
        let v = self.config.speed_mps;
        let xf = self.front_axle_x(tick);
        // Value references and values in the same order (reused buffers:
        // this runs several times per coupling iteration).
        let (vrs, vals) = (&mut self.input_vrs, &mut self.input_values);
        vrs.clear();
        vals.clear();
        for (i, c) in self.map.iter().enumerate() {
            let (r, dr) = self.road.elevation_and_slope(xf + c.x_offset_m, c.y_m);
            let (w, wd) = if with_deck {
                (self.deck.deflection_m[i], self.deck.deflection_rate_mps[i])
            } else {
                (0.0, 0.0)
            };
            vrs.push(c.elevation);
            vals.push(r - w);
            if let Some(rv) = c.rate {
                vrs.push(rv);
                vals.push(v * dr - wd);
            }
        }
        self.fmu.set(vrs, vals)
    }
}

impl CoSimSlave for FmuVehicle {
    type Input = DeckResponse;
    type Output = ContactLoads;
    type Info = VehicleInfo;

    fn info(&self) -> &VehicleInfo {
        &self.info
    }

    fn state(&self) -> SlaveState {
        self.lifecycle.state()
    }

    fn enter_initialization_mode(&mut self, start: Ticks) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.enter_initialization()?;
        self.tick = start;
        self.deck.deflection_m.fill(0.0);
        self.deck.deflection_rate_mps.fill(0.0);
        // The equilibrium surface: the road, the deck at rest and unloaded.
        self.push_surface(start, false)?;
        self.fmu.enter_initialization(start.as_seconds())
    }

    fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.exit_initialization()?;
        self.push_surface(self.tick, true)?;
        // SAFETY: our instance.
        let s = unsafe {
            self.fmu
                .binding
                .fmi3ExitInitializationMode(self.fmu.instance)
        };
        status(s, "fmi3ExitInitializationMode")
    }

    fn set_inputs(&mut self, input: &DeckResponse) -> Result<(), SlaveError> {
        self.lifecycle.require_io("set_inputs")?;
        if input.count as usize != self.map.len() {
            return Err(SlaveError::InvalidInput(format!(
                "deck response has {} contact entries, the FMU vehicle has {}",
                input.count,
                self.map.len()
            )));
        }
        self.deck.copy_valid_from(input);
        Ok(())
    }

    fn get_outputs(&mut self, out: &mut ContactLoads) -> Result<(), SlaveError> {
        self.lifecycle.require_io("get_outputs")?;
        self.push_surface(self.tick, true)?;
        self.fmu.get(&self.force_vrs, &mut self.forces)?;
        let f = &self.forces;
        let xf = self.front_axle_x(self.tick);
        out.tick = self.tick.0;
        out.count = self.map.len() as u32;
        for (i, c) in self.map.iter().enumerate() {
            let p = &mut out.points[i];
            p.x_m = xf + c.x_offset_m;
            p.y_m = c.y_m + self.config.lane_offset_m;
            p.vx_mps = self.config.speed_mps;
            p.wheel_id = c.wheel;
            p.reserved = 0;
            out.force_down_n[i] = f[i];
        }
        out.monitor.front_axle_x_m = xf;
        if let Some(vrs) = self.body {
            let mut m = [0.0; 3];
            self.fmu.get(&vrs, &mut m)?;
            out.monitor.body_displacement_m = m[0];
            out.monitor.body_acceleration_mps2 = m[1];
            out.monitor.body_pitch_rad = m[2];
        }
        if let Some(vr) = self.roll {
            let mut m = [0.0];
            self.fmu.get(&[vr], &mut m)?;
            out.monitor.body_roll_rad = m[0];
        }
        Ok(())
    }

    fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.begin_step(current, self.tick, step)?;
        let next = current.plus(step);
        self.push_surface(next, true)?;
        let (mut event, mut terminate, mut early, mut last) = (false, false, false, 0.0);
        // SAFETY: our instance; output arguments live for the call.
        let s = unsafe {
            self.fmu.binding.fmi3DoStep(
                self.fmu.instance,
                current.as_seconds(),
                step.as_seconds(),
                false,
                &mut event,
                &mut terminate,
                &mut early,
                &mut last,
            )
        };
        let outcome = status(s, "fmi3DoStep")?;
        if terminate {
            return Err(SlaveError::Fatal(
                "the FMU asked to terminate the simulation".into(),
            ));
        }
        self.tick = next;
        Ok(outcome)
    }

    fn save_state(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.require_step_mode("save_state")?;
        if !self.can_state {
            return Err(SlaveError::Fatal(
                "the FMU does not support fmi3GetFMUState (canGetAndSetFMUState is not true): implicit coupling needs rollbacks; use coupling.scheme = \"explicit\"".into(),
            ));
        }
        // SAFETY: our instance; `state` is NULL or a state of this instance (reused).
        let s = unsafe {
            self.fmu
                .binding
                .fmi3GetFMUState(self.fmu.instance, &mut self.fmu.state)
        };
        let _ = status(s, "fmi3GetFMUState")?;
        self.checkpoint.save(&(self.tick, self.deck));
        Ok(())
    }

    fn restore_state(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.require_step_mode("restore_state")?;
        if self.fmu.state.is_null() {
            return Err(SlaveError::Fatal("restore_state before save_state".into()));
        }
        // SAFETY: a state of this instance.
        let s = unsafe {
            self.fmu
                .binding
                .fmi3SetFMUState(self.fmu.instance, self.fmu.state)
        };
        let _ = status(s, "fmi3SetFMUState")?;
        let mut saved = (self.tick, self.deck);
        self.checkpoint.restore(&mut saved)?;
        (self.tick, self.deck) = saved;
        Ok(())
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        self.lifecycle.terminate()?;
        if self.fmu.binding.fmi3Terminate.is_ok() {
            // SAFETY: our instance.
            let _ = unsafe { self.fmu.binding.fmi3Terminate(self.fmu.instance) };
        }
        Ok(())
    }
}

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
