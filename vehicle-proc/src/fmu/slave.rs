//! [`FmuVehicle`]: an FMI 3.0 Co-Simulation FMU served as vbi's vehicle slave.
//!
//! The host owns the road profile and the kinematics: contact `i` is at
//! `x_front(t) + x_offset_i`, its surface is `r(x) − w` and the rate
//! `v r′(x) − ẇ_total`. Surfaces are pushed to the FMU for the time they
//! belong to: at `t₀` before `fmi3EnterInitializationMode` (the equilibrium
//! surface, deck unloaded), at the step's end before `fmi3DoStep`, and at the
//! current time before reading outputs.

use std::path::Path;

use interfaces::{
    Checkpoint, CoSimSlave, ContactLayout, ContactLoads, DeckResponse, InterfaceData, Lifecycle,
    SlaveError, SlaveState, StepOutcome, Ticks, VehicleConfig, VehicleDescription,
};

use super::binding::{status, Loaded};
use super::description::{contact_map, open, Causality, ContactMap, Opened};
use crate::params::{FmuParams, VehicleModel};
use crate::road::{build_road, Road};
use crate::setup::VehicleSetup;
use crate::slave::BuildError;

/// An FMU vehicle driving at constant speed (`[vehicle] model = "fmu"`).
#[derive(Debug)]
pub struct FmuVehicle {
    info: VehicleDescription,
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

/// The description of an FMU vehicle before instantiation: contacts from
/// the mapping or the naming convention, state support; the static loads
/// (which need an instance) are 0 and the axle loads empty until then.
pub fn describe(
    p: &FmuParams,
    setup: &VehicleSetup,
    config: &VehicleConfig,
) -> Result<VehicleDescription, BuildError> {
    let path = Path::new(&p.fmu);
    // Problems with the file are problems with the key that names it.
    let keyed = |e: BuildError| match e {
        BuildError::Fmu(allowed) => BuildError::Invalid(vec![interfaces::ParamError {
            key: "vehicle.fmu".into(),
            value: format!(
                "{:?}",
                setup.tables["vehicle"]["fmu"].as_str().unwrap_or(&p.fmu)
            ),
            allowed,
        }]),
        other => other,
    };
    let o = open(path).map_err(keyed)?;
    let d = &o.description;
    let map = contact_map(p, d, path).map_err(keyed)?;
    let zeros = vec![0.0; map.len()];
    let mut info = description(d, &map, &zeros, config);
    info.static_axle_loads_n.clear();
    info.tables = setup.tables.clone();
    Ok(info)
}

fn description(
    d: &super::description::Description,
    map: &[ContactMap],
    static_loads: &[f64],
    config: &VehicleConfig,
) -> VehicleDescription {
    let contacts: Vec<ContactLayout> = map
        .iter()
        .zip(static_loads)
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
    VehicleDescription {
        model: format!("fmu:{}", d.model_name),
        dof_names: Vec::new(),
        total_mass_kg: static_loads.iter().sum::<f64>() / config.gravity_mps2,
        static_axle_loads_n: axle_loads,
        wheelbase_m: contacts.iter().map(|c| -c.offset_x_m).fold(0.0, f64::max),
        contacts,
        frequencies_hz: Vec::new(),
        modes: Vec::new(),
        can_save_state: d.can_state,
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
        let road = build_road(&setup.road, config.path_m)?;
        let mut info = description(&opened.description, &map, &static_loads, config);
        info.tables = setup.tables.clone();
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
    type Info = VehicleDescription;

    fn info(&self) -> &VehicleDescription {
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
