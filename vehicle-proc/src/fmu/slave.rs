//! [`FmuVehicle`]: an FMI 3.0 Co-Simulation FMU served as vbi's vehicle slave.
//!
//! The host owns the road profile and the kinematics: contact `i` is at
//! `x_front(t) + x_offset_i`, its surface is `r(x) − w` and the rate
//! `v r′(x) − ẇ_total`. Surfaces are pushed to the FMU for the time they
//! belong to:
//!
//! * before `fmi3EnterInitializationMode`: the surface at `t₀` with the deck
//!   at rest and unloaded (the vehicle starts in equilibrium on it); before
//!   `fmi3ExitInitializationMode`: the surface with the deck of `t₀`;
//! * before `fmi3DoStep(t, h)`: by the FMI standard (`start-of-step`, the
//!   default), the surface at `t` with the deck accepted at `t`, and its rate
//!   (which an FMU may use to extrapolate over the step); for FMUs declaring
//!   `end-of-step` (vbi's own), the surface at `t + h` with the deck of the
//!   current coupling iterate — what the built-in vehicles integrate;
//! * before reading outputs: the surface at the current time with the current
//!   deck inputs (contact forces are direct-feedthrough outputs).
//!
//! Capabilities are respected: the FMU is instantiated once (the static
//! loads are read in initialization mode and the instance reset with
//! `fmi3Reset`), FMU-state support decides whether implicit coupling may roll
//! it back, and `canHandleVariableCommunicationStepSize` whether the
//! orchestrator may halve a window (both in the description).

use std::path::Path;

use interfaces::{
    Checkpoint, CoSimSlave, ContactLayout, ContactLoads, DeckResponse, InterfaceData, Lifecycle,
    ParamError, SlaveError, SlaveState, StepOutcome, Ticks, VehicleConfig, VehicleDescription,
};

use super::binding::{status, Loaded};
use super::description::{
    contact_map, monitor_map, open, read_description, Causality, ContactMap, Description, Opened,
};
use crate::params::{FmuParams, InputTiming, VehicleModel};
use crate::road::{build_road, Road};
use crate::setup::VehicleSetup;
use crate::slave::BuildError;

/// What the host keeps of its time: the tick, the deck inputs valid at it
/// (the start-of-step surface of the next step) and the current inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
struct HostState {
    tick: Ticks,
    deck_at_tick: DeckResponse,
    deck: DeckResponse,
}

/// An FMU vehicle driving at constant speed (`[vehicle] model = "fmu"`).
#[derive(Debug)]
pub struct FmuVehicle {
    info: VehicleDescription,
    lifecycle: Lifecycle,
    config: VehicleConfig,
    road: Box<dyn Road>,
    map: Vec<ContactMap>,
    /// Body monitors the FMU reports: (name, value reference).
    monitors: Vec<(&'static str, u32)>,
    monitor_vrs: Vec<u32>,
    monitor_values: Vec<f64>,
    timing: InputTiming,
    force_vrs: Vec<u32>,
    forces: Vec<f64>,
    input_vrs: Vec<u32>,
    input_values: Vec<f64>,
    can_state: bool,
    fmu: Loaded,
    /// Keeps the unpacked archive alive while the library is loaded.
    _opened: Box<Opened>,
    host: HostState,
    checkpoint: Checkpoint<HostState>,
}

/// Problems with the file or its variables are problems with the keys that name them.
fn keyed(setup: &VehicleSetup, p: &FmuParams) -> impl Fn(BuildError) -> BuildError {
    let written = setup.tables["vehicle"]["fmu"]
        .as_str()
        .unwrap_or(&p.fmu)
        .to_owned();
    move |e| match e {
        BuildError::Fmu(allowed) => BuildError::Invalid(vec![ParamError {
            key: "vehicle.fmu".into(),
            value: format!("{written:?}"),
            allowed,
        }]),
        other => other,
    }
}

/// The input timing of an FMU: the scenario's, else the FMU's declaration,
/// else the FMI standard's.
fn input_timing(p: &FmuParams, d: &Description) -> InputTiming {
    p.input_timing
        .or(d.declared_input_timing)
        .unwrap_or(InputTiming::StartOfStep)
}

/// The description of an FMU vehicle before instantiation: contacts and
/// monitors from the mapping or the naming convention, capabilities; the
/// static loads (which need an instance) are 0 and the axle loads empty
/// until then. Reads the model description only (no binary is loaded).
pub fn describe(
    p: &FmuParams,
    setup: &VehicleSetup,
    config: &VehicleConfig,
) -> Result<VehicleDescription, BuildError> {
    let path = Path::new(&p.fmu);
    let key = keyed(setup, p);
    let d = read_description(path).map_err(&key)?;
    let map = contact_map(p, &d, path).map_err(&key)?;
    let monitors = monitor_map(p, &d, path).map_err(&key)?;
    check_parameters(p, &d, path)?;
    let zeros = vec![0.0; map.len()];
    let mut info = description(&d, &map, &monitors, &zeros, config);
    info.static_axle_loads_n.clear();
    info.tables = setup.tables.clone();
    Ok(info)
}

/// The parameters of `p` as (value references, values), each checked to be
/// a Float64 parameter of the FMU.
fn check_parameters(
    p: &FmuParams,
    d: &Description,
    path: &Path,
) -> Result<(Vec<u32>, Vec<f64>), BuildError> {
    let mut out = (Vec::new(), Vec::new());
    let mut errors = Vec::new();
    for (name, &v) in &p.parameters {
        match d.var(name) {
            Some(var) if var.causality == Causality::Parameter && var.kind == "Float64" => {
                out.0.push(var.value_reference);
                out.1.push(v);
            }
            Some(var) => errors.push(ParamError {
                key: format!("vehicle.parameters.\"{name}\""),
                value: interfaces::validation::number(v),
                allowed: format!(
                    "FMU `{}`: `{name}` is a {} with causality {:?}, not a Float64 parameter",
                    path.display(),
                    var.kind,
                    var.causality
                ),
            }),
            None => errors.push(ParamError {
                key: format!("vehicle.parameters.\"{name}\""),
                value: interfaces::validation::number(v),
                allowed: format!(
                    "FMU `{}` has no parameter `{name}` (its parameters: {})",
                    path.display(),
                    d.parameter_names().join(", ")
                ),
            }),
        }
    }
    if errors.is_empty() {
        Ok(out)
    } else {
        Err(BuildError::Invalid(errors))
    }
}

fn description(
    d: &Description,
    map: &[ContactMap],
    monitors: &[(&'static str, u32)],
    static_loads: &[f64],
    config: &VehicleConfig,
) -> VehicleDescription {
    let contacts: Vec<ContactLayout> = map
        .iter()
        .zip(static_loads)
        .map(|(c, &f)| ContactLayout {
            wheel_id: c.wheel,
            cell_m: [0.0; 2],
            axle: c.axle,
            offset_x_m: c.x_offset_m,
            y_m: c.y_m + config.lane_offset_m,
            static_load_n: f,
            static_lateral_load_n: 0.0,
            static_longitudinal_load_n: 0.0,
            steady_turn_loads_n: None,
        })
        .collect();
    let axles = map.iter().map(|c| c.axle as usize + 1).max().unwrap_or(0);
    let mut axle_loads = vec![0.0; axles];
    for c in &contacts {
        axle_loads[c.axle as usize] += c.static_load_n;
    }
    VehicleDescription {
        model: format!("fmu:{}", d.model_name),
        dof_names: Vec::new(),
        total_mass_kg: static_loads.iter().sum::<f64>() / config.gravity_mps2,
        static_axle_loads_n: axle_loads,
        wheelbase_m: contacts.iter().map(|c| -c.offset_x_m).fold(0.0, f64::max),
        contacts,
        frequencies_hz: Vec::new(),
        modes: Vec::new(),
        can_save_state: d.capabilities.can_get_and_set_fmu_state,
        can_vary_step: d.capabilities.can_handle_variable_communication_step_size,
        monitors: monitors.iter().map(|m| m.0.to_owned()).collect(),
        // A hosted FMU exchanges the vertical interface only.
        motion_monitors: Vec::new(),
        contact_interface: Default::default(),
        lateral_dof_names: Vec::new(),
        lateral_limits: None,
        tables: Default::default(),
    }
}

impl FmuVehicle {
    /// Loads and instantiates the FMU of a `model = "fmu"` configuration.
    pub fn new(config: &VehicleConfig) -> Result<Self, BuildError> {
        Self::with_setup(config, &VehicleSetup::parse(config)?)
    }

    /// Loads and instantiates the FMU of `setup` (`model = "fmu"`).
    pub fn with_setup(config: &VehicleConfig, setup: &VehicleSetup) -> Result<Self, BuildError> {
        let VehicleModel::Fmu(p) = &setup.model else {
            return Err(BuildError::Fmu(
                "FmuVehicle hosts `model = \"fmu\"` only".into(),
            ));
        };
        let path = Path::new(&p.fmu);
        let key = keyed(setup, p);
        let opened = open(path).map_err(&key)?;
        let d = &opened.description;
        let map = contact_map(p, d, path).map_err(&key)?;
        let monitors = monitor_map(p, d, path).map_err(&key)?;
        let params = check_parameters(p, d, path)?;
        fn fail(what: &'static str) -> impl Fn(SlaveError) -> BuildError {
            move |e| BuildError::Fmu(format!("{what}: {e}"))
        }
        // One instance (canBeInstantiatedOnlyOncePerProcess is honoured by
        // never making a second): the static loads are its forces on a flat,
        // unloaded deck right after entering initialization; fmi3Reset then
        // returns it to the instantiated state.
        let mut fmu = Loaded::instantiate(&opened, "vbi-vehicle", p.logging)?;
        fmu.set(&params.0, &params.1)
            .map_err(fail("setting parameters"))?;
        let _ = fmu
            .enter_initialization(0.0)
            .map_err(fail("static loads"))?;
        let force_vrs: Vec<u32> = map.iter().map(|c| c.force).collect();
        let mut static_loads = vec![0.0; force_vrs.len()];
        fmu.get(&force_vrs, &mut static_loads)
            .map_err(fail("static loads"))?;
        match fmu.reset() {
            Some(r) => {
                let _ = r.map_err(fail("fmi3Reset after reading the static loads"))?;
            }
            None if d.capabilities.can_be_instantiated_only_once_per_process => {
                return Err(BuildError::Fmu(format!(
                    "FMU `{}`: reading the static loads needs a second instance or fmi3Reset, and the FMU has no fmi3Reset but canBeInstantiatedOnlyOncePerProcess = true",
                    path.display()
                )))
            }
            None => {
                drop(fmu);
                fmu = Loaded::instantiate(&opened, "vbi-vehicle", p.logging)?;
            }
        }
        fmu.set(&params.0, &params.1)
            .map_err(fail("setting parameters"))?;
        let road = build_road(&setup.road, config.path_m)?;
        let mut info = description(d, &map, &monitors, &static_loads, config);
        info.tables = setup.tables.clone();
        let n = map.len();
        let deck = DeckResponse {
            count: n as u32,
            ..DeckResponse::default()
        };
        Ok(Self {
            info,
            lifecycle: Lifecycle::default(),
            config: config.clone(),
            road,
            monitor_vrs: monitors.iter().map(|m| m.1).collect(),
            monitor_values: vec![0.0; monitors.len()],
            monitors,
            timing: input_timing(p, d),
            force_vrs,
            forces: vec![0.0; n],
            input_vrs: Vec::with_capacity(2 * n),
            input_values: Vec::with_capacity(2 * n),
            can_state: d.capabilities.can_get_and_set_fmu_state,
            fmu,
            _opened: Box::new(opened),
            host: HostState {
                tick: Ticks::ZERO,
                deck_at_tick: deck,
                deck,
            },
            checkpoint: Checkpoint::default(),
            map,
        })
    }

    /// The input timing in use.
    #[must_use]
    pub fn input_timing(&self) -> InputTiming {
        self.timing
    }

    fn front_axle_x(&self, tick: Ticks) -> f64 {
        self.config.front_axle_start_m + self.config.speed_mps * tick.as_seconds()
    }

    /// Pushes the surface under every contact at `tick`, with the deck
    /// `deck` (`None`: at rest, unloaded).
    fn push_surface(&mut self, tick: Ticks, deck: Option<DeckResponse>) -> Result<(), SlaveError> {
        let v = self.config.speed_mps;
        let xf = self.front_axle_x(tick);
        // Value references and values in the same order (reused buffers:
        // this runs several times per coupling iteration).
        let (vrs, vals) = (&mut self.input_vrs, &mut self.input_values);
        vrs.clear();
        vals.clear();
        for (i, c) in self.map.iter().enumerate() {
            let (r, dr) = self.road.elevation_and_slope(xf + c.x_offset_m, c.y_m);
            let (w, wd) = deck.as_ref().map_or((0.0, 0.0), |d| {
                (d.deflection_m[i], d.deflection_rate_mps[i])
            });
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
    type Info = VehicleDescription;

    fn info(&self) -> &VehicleDescription {
        &self.info
    }

    fn state(&self) -> SlaveState {
        self.lifecycle.state()
    }

    fn enter_initialization_mode(&mut self, start: Ticks) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.enter_initialization()?;
        self.host.tick = start;
        for d in [&mut self.host.deck, &mut self.host.deck_at_tick] {
            d.deflection_m.fill(0.0);
            d.deflection_rate_mps.fill(0.0);
        }
        // The equilibrium surface: the road, the deck at rest and unloaded.
        self.push_surface(start, None)?;
        self.fmu.enter_initialization(start.as_seconds())
    }

    fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.exit_initialization()?;
        self.host.deck_at_tick = self.host.deck;
        self.push_surface(self.host.tick, Some(self.host.deck))?;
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
        self.host.deck.copy_valid_from(input);
        Ok(())
    }

    fn get_outputs(&mut self, out: &mut ContactLoads) -> Result<(), SlaveError> {
        self.lifecycle.require_io("get_outputs")?;
        self.push_surface(self.host.tick, Some(self.host.deck))?;
        self.fmu.get(&self.force_vrs, &mut self.forces)?;
        let f = &self.forces;
        let xf = self.front_axle_x(self.host.tick);
        out.tick = self.host.tick.0;
        out.count = self.map.len() as u32;
        for (i, c) in self.map.iter().enumerate() {
            let p = &mut out.points[i];
            p.x_m = xf + c.x_offset_m;
            p.y_m = c.y_m + self.config.lane_offset_m;
            p.vx_mps = self.config.speed_mps;
            p.vy_mps = 0.0;
            p.wheel_id = c.wheel;
            p.reserved = 0;
            out.force_down_n[i] = f[i];
            out.force_lateral_n[i] = 0.0;
            out.force_longitudinal_n[i] = 0.0;
            out.slip_angle_rad[i] = 0.0;
        }
        out.monitor = interfaces::VehicleMonitor {
            front_axle_x_m: xf,
            ..Default::default()
        };
        if !self.monitor_vrs.is_empty() {
            self.fmu.get(&self.monitor_vrs, &mut self.monitor_values)?;
            for (&(name, _), &v) in self.monitors.iter().zip(&self.monitor_values) {
                let m = &mut out.monitor;
                match name {
                    "body_displacement" => m.body_displacement_m = v,
                    "body_acceleration" => m.body_acceleration_mps2 = v,
                    "body_pitch" => m.body_pitch_rad = v,
                    _ => m.body_roll_rad = v,
                }
            }
        }
        Ok(())
    }

    fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
        self.lifecycle.begin_step(current, self.host.tick, step)?;
        let next = current.plus(step);
        match self.timing {
            InputTiming::StartOfStep => self.push_surface(current, Some(self.host.deck_at_tick))?,
            InputTiming::EndOfStep => self.push_surface(next, Some(self.host.deck))?,
        }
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
        self.host.tick = next;
        // The inputs of this step's end are the next step's start.
        self.host.deck_at_tick = self.host.deck;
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
        self.checkpoint.save(&self.host);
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
        self.checkpoint.restore(&mut self.host)?;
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
