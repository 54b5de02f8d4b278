//! # vbi-vehicle — vbi's vehicles as an FMI 3.0 Co-Simulation FMU
//!
//! The shared library inside the archives `vbi fmu export` writes. It reads
//! `resources/vehicle.json` (an [`FmuSpec`]: the vehicle model, contact model
//! and gravity), derives the variable [`Layout`] from it — the same code the
//! exporter used for `modelDescription.xml` — and runs a
//! [`vehicle_proc::BuiltinVehicle`] on a smooth road: the FMU's inputs are the
//! whole surface under each contact (road + deck, `r − w`) and its rate.
//!
//! FMI 3.0 semantics implemented here:
//! * Co-Simulation only (`fmi3InstantiateModelExchange`/`…ScheduledExecution`
//!   return NULL), no event mode, fixed or variable communication steps;
//! * inputs set before `fmi3EnterInitializationMode` define the surface the
//!   vehicle starts in equilibrium on; inputs set before `fmi3DoStep(t, h)` are
//!   the surface at `t + h` (the end of the step, as vbi's implicit coupling);
//! * `fmi3GetFMUState`/`fmi3SetFMUState`/`fmi3FreeFMUState` keep any number of
//!   states; `fmi3SerializeFMUState`/`fmi3DeserializeFMUState` round-trip them
//!   through bytes;
//! * every other FMI 3.0 function exists (importers such as FMPy resolve them
//!   all) and returns `fmi3Error`.
//!
//! No Rust panic crosses the C boundary: each entry point catches it and
//! returns `fmi3Fatal`.

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

use interfaces::{CoSimSlave, ContactLoads, DeckResponse, SlaveError, StepOutcome, Ticks};
pub use vehicle_proc::fmu::layout::{FmuSpec, Layout, Quantity};
use vehicle_proc::{BuiltinVehicle, VehicleSnapshot};

const OK: c_int = 0;
const WARNING: c_int = 1;
const DISCARD: c_int = 2;
const ERROR: c_int = 3;
const FATAL: c_int = 4;

type LogCallback = Option<
    unsafe extern "C" fn(
        env: *mut c_void,
        status: c_int,
        category: *const c_char,
        msg: *const c_char,
    ),
>;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Instantiated,
    Initialization,
    Step,
    Terminated,
}

/// One FMU instance.
struct Instance {
    layout: Layout,
    values: Vec<f64>,
    vehicle: Option<BuiltinVehicle>,
    elevation: Vec<f64>,
    rate: Vec<f64>,
    loads: ContactLoads,
    /// Inputs changed since the outputs were computed.
    dirty: bool,
    time: f64,
    phase: Phase,
    log: LogCallback,
    env: *mut c_void,
    name: CString,
}

/// A saved FMU state (`fmi3FMUState` points at one of these).
struct SavedState {
    snapshot: VehicleSnapshot,
    elevation: Vec<f64>,
    rate: Vec<f64>,
    time: f64,
    phase: Phase,
}

impl Instance {
    fn fail(&self, status: c_int, msg: &str) -> c_int {
        if let Some(log) = self.log {
            let cat = CString::new("logStatusError").expect("no NUL");
            let m = CString::new(format!("{}: {msg}", self.name.to_string_lossy()))
                .unwrap_or_else(|_| CString::new("error").expect("no NUL"));
            // SAFETY: the importer's callback with its own environment pointer.
            unsafe { log(self.env, status, cat.as_ptr(), m.as_ptr()) };
        }
        status
    }

    fn deck(&self) -> DeckResponse {
        let n = self.elevation.len();
        let mut d = DeckResponse {
            count: n as u32,
            ..DeckResponse::default()
        };
        // Surface s = r − w with r ≡ 0 inside: w = −s, and likewise the rate.
        for i in 0..n {
            d.deflection_m[i] = -self.elevation[i];
            d.deflection_rate_mps[i] = -self.rate[i];
        }
        d
    }

    fn refresh(&mut self) -> Result<(), SlaveError> {
        let deck = self.deck();
        if let Some(v) = self.vehicle.as_mut() {
            v.set_inputs(&deck)?;
            v.get_outputs(&mut self.loads)?;
        }
        self.dirty = false;
        Ok(())
    }

    fn enter_initialization(&mut self, start: f64) -> Result<(), String> {
        let spec = self
            .layout
            .spec_with(&self.values)
            .map_err(|e| e.to_string())?;
        let mut v = vehicle_proc::fmu::layout::build_vehicle(&spec).map_err(|e| e.to_string())?;
        let w0: Vec<f64> = self.elevation.iter().map(|e| -e).collect();
        v.set_initial_deflection(&w0);
        let start_tick =
            Ticks::from_seconds(start).ok_or_else(|| format!("bad start time {start} s"))?;
        let _ = v
            .enter_initialization_mode(start_tick)
            .map_err(|e| e.to_string())?;
        self.vehicle = Some(v);
        self.time = start;
        self.phase = Phase::Initialization;
        self.refresh().map_err(|e| e.to_string())
    }

    fn get_f64(&mut self, vr: u32) -> Result<f64, String> {
        let q = self
            .layout
            .quantity(vr)
            .ok_or_else(|| format!("no Float64 variable with value reference {vr}"))?;
        if self.dirty && matches!(q, Quantity::Force(_) | Quantity::Body(_)) {
            self.refresh().map_err(|e| e.to_string())?;
        }
        let c = &self.layout.contacts;
        Ok(match q {
            Quantity::Time => self.time,
            Quantity::Elevation(i) => self.elevation[i],
            Quantity::ElevationRate(i) => self.rate[i],
            Quantity::Force(i) => self.loads.force_down_n[i],
            Quantity::XOffset(i) => c[i].offset_x_m,
            Quantity::Y(i) => c[i].y_m,
            Quantity::Body(0) => self.loads.monitor.body_displacement_m,
            Quantity::Body(1) => self.loads.monitor.body_acceleration_mps2,
            Quantity::Body(2) => self.loads.monitor.body_pitch_rad,
            Quantity::Body(_) => self.loads.monitor.body_roll_rad,
            Quantity::Parameter(k) => self.values[k],
            Quantity::Axle(_) | Quantity::Wheel(_) => {
                return Err(format!("value reference {vr} is an Int32"))
            }
        })
    }

    fn set_f64(&mut self, vr: u32, x: f64) -> Result<(), String> {
        if self.phase == Phase::Terminated {
            return Err("the instance is terminated".into());
        }
        match self.layout.quantity(vr) {
            Some(Quantity::Elevation(i)) => self.elevation[i] = x,
            Some(Quantity::ElevationRate(i)) => self.rate[i] = x,
            Some(Quantity::Parameter(k)) => {
                if self.phase != Phase::Instantiated {
                    return Err(format!(
                        "{} is a fixed parameter: set it before fmi3EnterInitializationMode",
                        self.layout.parameters[k].name
                    ));
                }
                self.values[k] = x;
            }
            Some(_) => return Err(format!("value reference {vr} cannot be set")),
            None => return Err(format!("no Float64 variable with value reference {vr}")),
        }
        self.dirty = true;
        Ok(())
    }
}

/// Runs `f` on the instance behind `inst`, mapping panics to `fmi3Fatal`.
fn with(inst: *mut c_void, f: impl FnOnce(&mut Instance) -> c_int) -> c_int {
    if inst.is_null() {
        return ERROR;
    }
    // SAFETY: `inst` was returned by fmi3InstantiateCoSimulation and not yet freed
    // (the FMI contract); one instance is never used from two threads at once.
    let i = unsafe { &mut *inst.cast::<Instance>() };
    catch_unwind(AssertUnwindSafe(|| f(i))).unwrap_or(FATAL)
}

/// # Safety
/// FMI 3.0 contract.
#[no_mangle]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

/// # Safety
/// FMI 3.0 contract: C strings valid or NULL.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instance_name: *const c_char,
    instantiation_token: *const c_char,
    resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    event_mode_used: bool,
    _early_return_allowed: bool,
    _required: *const u32,
    _n_required: usize,
    env: *mut c_void,
    log: LogCallback,
    _intermediate: *mut c_void,
) -> *mut c_void {
    let res = catch_unwind(AssertUnwindSafe(|| {
        let s = |p: *const c_char| {
            if p.is_null() {
                String::new()
            } else {
                // SAFETY: NUL-terminated string from the importer.
                unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
            }
        };
        let name = s(instance_name);
        let report = |msg: String| {
            if let Some(l) = log {
                let cat = CString::new("logStatusError").expect("no NUL");
                let m = CString::new(format!("{name}: {msg}")).unwrap_or_default();
                // SAFETY: importer's callback.
                unsafe { l(env, ERROR, cat.as_ptr(), m.as_ptr()) };
            }
        };
        if event_mode_used {
            report("event mode is not supported".into());
            return std::ptr::null_mut();
        }
        let mut dir = s(resource_path);
        if let Some(rest) = dir.strip_prefix("file://") {
            dir = rest.to_owned();
        }
        let layout = match Layout::from_resources(&PathBuf::from(&dir)) {
            Ok(l) => l,
            Err(e) => {
                report(format!("resources at {dir:?}: {e}"));
                return std::ptr::null_mut();
            }
        };
        let token = s(instantiation_token);
        if token != layout.token {
            report(format!(
                "instantiation token {token:?} does not match this FMU ({:?})",
                layout.token
            ));
            return std::ptr::null_mut();
        }
        let n = layout.contacts.len();
        let inst = Box::new(Instance {
            values: layout.parameters.iter().map(|p| p.value).collect(),
            layout,
            vehicle: None,
            elevation: vec![0.0; n],
            rate: vec![0.0; n],
            loads: ContactLoads::default(),
            dirty: true,
            time: 0.0,
            phase: Phase::Instantiated,
            log,
            env,
            name: CString::new(name).unwrap_or_default(),
        });
        Box::into_raw(inst).cast::<c_void>()
    }));
    res.unwrap_or(std::ptr::null_mut())
}

/// # Safety
/// FMI 3.0 contract.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(inst: *mut c_void) {
    if !inst.is_null() {
        // SAFETY: created by Box::into_raw in fmi3InstantiateCoSimulation.
        drop(unsafe { Box::from_raw(inst.cast::<Instance>()) });
    }
}

/// # Safety
/// FMI 3.0 contract.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    inst: *mut c_void,
    _on: bool,
    _n: usize,
    _categories: *const *const c_char,
) -> c_int {
    with(inst, |_| OK)
}

/// # Safety
/// FMI 3.0 contract.
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    inst: *mut c_void,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    _stop_defined: bool,
    _stop_time: f64,
) -> c_int {
    with(inst, |i| {
        if i.phase != Phase::Instantiated {
            return i.fail(
                ERROR,
                "fmi3EnterInitializationMode is only allowed once, after instantiation",
            );
        }
        match i.enter_initialization(start_time) {
            Ok(()) => OK,
            Err(e) => i.fail(ERROR, &e),
        }
    })
}

/// # Safety
/// FMI 3.0 contract.
#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(inst: *mut c_void) -> c_int {
    with(inst, |i| {
        if i.phase != Phase::Initialization {
            return i.fail(
                ERROR,
                "fmi3ExitInitializationMode outside initialization mode",
            );
        }
        let deck = i.deck();
        let v = i.vehicle.as_mut().expect("built in initialization");
        let r = v
            .set_inputs(&deck)
            .and_then(|()| v.exit_initialization_mode().map(|_| ()));
        if let Err(e) = r {
            return i.fail(ERROR, &e.to_string());
        }
        i.phase = Phase::Step;
        match i.refresh() {
            Ok(()) => OK,
            Err(e) => i.fail(ERROR, &e.to_string()),
        }
    })
}

/// # Safety
/// FMI 3.0 contract: the pointers are valid for the call.
#[no_mangle]
pub unsafe extern "C" fn fmi3DoStep(
    inst: *mut c_void,
    current: f64,
    step: f64,
    _no_set_state_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> c_int {
    with(inst, |i| {
        let flag = |p: *mut bool| {
            if !p.is_null() {
                // SAFETY: output argument of the importer.
                unsafe { *p = false };
            }
        };
        flag(event_handling_needed);
        flag(terminate_simulation);
        flag(early_return);
        let set_last = |t: f64| {
            if !last_successful_time.is_null() {
                // SAFETY: output argument of the importer.
                unsafe { *last_successful_time = t };
            }
        };
        set_last(i.time);
        if i.phase != Phase::Step {
            return i.fail(ERROR, "fmi3DoStep outside step mode");
        }
        let (Some(t), Some(h)) = (Ticks::from_seconds(current), Ticks::from_seconds(step)) else {
            return i.fail(ERROR, &format!("bad time {current} s or step {step} s"));
        };
        let deck = i.deck();
        let v = i.vehicle.as_mut().expect("built in initialization");
        let status = match v.set_inputs(&deck).and_then(|()| v.do_step(t, h)) {
            Ok(StepOutcome::Ok) => OK,
            Ok(StepOutcome::Warning(w)) => i.fail(WARNING, &w),
            Err(SlaveError::Discard(m)) => return i.fail(DISCARD, &m),
            Err(e) => return i.fail(ERROR, &e.to_string()),
        };
        i.time = current + step;
        set_last(i.time);
        match i.refresh() {
            Ok(()) => status,
            Err(e) => i.fail(ERROR, &e.to_string()),
        }
    })
}

/// # Safety
/// FMI 3.0 contract: arrays of the given lengths.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(
    inst: *mut c_void,
    vrs: *const u32,
    nvr: usize,
    values: *mut f64,
    n_values: usize,
) -> c_int {
    with(inst, |i| {
        if nvr != n_values || (nvr > 0 && (vrs.is_null() || values.is_null())) {
            return i.fail(
                ERROR,
                "fmi3GetFloat64: scalar variables only (nValues = nvr)",
            );
        }
        for k in 0..nvr {
            // SAFETY: arrays of length nvr (FMI contract).
            let vr = unsafe { *vrs.add(k) };
            match i.get_f64(vr) {
                // SAFETY: as above.
                Ok(x) => unsafe { *values.add(k) = x },
                Err(e) => return i.fail(ERROR, &e),
            }
        }
        OK
    })
}

/// # Safety
/// FMI 3.0 contract: arrays of the given lengths.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(
    inst: *mut c_void,
    vrs: *const u32,
    nvr: usize,
    values: *const f64,
    n_values: usize,
) -> c_int {
    with(inst, |i| {
        if nvr != n_values || (nvr > 0 && (vrs.is_null() || values.is_null())) {
            return i.fail(
                ERROR,
                "fmi3SetFloat64: scalar variables only (nValues = nvr)",
            );
        }
        for k in 0..nvr {
            // SAFETY: arrays of length nvr (FMI contract).
            let (vr, x) = unsafe { (*vrs.add(k), *values.add(k)) };
            if let Err(e) = i.set_f64(vr, x) {
                return i.fail(ERROR, &e);
            }
        }
        OK
    })
}

/// # Safety
/// FMI 3.0 contract: arrays of the given lengths.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetInt32(
    inst: *mut c_void,
    vrs: *const u32,
    nvr: usize,
    values: *mut i32,
    n_values: usize,
) -> c_int {
    with(inst, |i| {
        if nvr != n_values || (nvr > 0 && (vrs.is_null() || values.is_null())) {
            return i.fail(ERROR, "fmi3GetInt32: scalar variables only");
        }
        for k in 0..nvr {
            // SAFETY: arrays of length nvr.
            let vr = unsafe { *vrs.add(k) };
            let c = &i.layout.contacts;
            let x = match i.layout.quantity(vr) {
                Some(Quantity::Axle(j)) => c[j].axle as i32,
                Some(Quantity::Wheel(j)) => c[j].wheel_id as i32,
                _ => {
                    return i.fail(
                        ERROR,
                        &format!("no Int32 variable with value reference {vr}"),
                    )
                }
            };
            // SAFETY: as above.
            unsafe { *values.add(k) = x };
        }
        OK
    })
}

/// # Safety
/// FMI 3.0 contract.
#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(inst: *mut c_void) -> c_int {
    with(inst, |i| {
        i.phase = Phase::Terminated;
        OK
    })
}

/// # Safety
/// FMI 3.0 contract.
#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(inst: *mut c_void) -> c_int {
    with(inst, |i| {
        let n = i.layout.contacts.len();
        i.values = i.layout.parameters.iter().map(|p| p.value).collect();
        i.vehicle = None;
        i.elevation = vec![0.0; n];
        i.rate = vec![0.0; n];
        i.time = 0.0;
        i.dirty = true;
        i.phase = Phase::Instantiated;
        OK
    })
}

fn state_support(i: &Instance) -> Result<(), c_int> {
    if !i.layout.spec.can_get_and_set_state {
        return Err(i.fail(ERROR, "this FMU was exported without FMU-state support"));
    }
    if i.vehicle.is_none() {
        return Err(i.fail(ERROR, "FMU state is available from initialization mode on"));
    }
    Ok(())
}

/// # Safety
/// FMI 3.0 contract: `state` points at a state handle (NULL or one of ours).
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFMUState(inst: *mut c_void, state: *mut *mut c_void) -> c_int {
    with(inst, |i| {
        if let Err(s) = state_support(i) {
            return s;
        }
        if state.is_null() {
            return i.fail(ERROR, "fmi3GetFMUState: NULL state pointer");
        }
        let saved = SavedState {
            snapshot: i.vehicle.as_ref().expect("checked").snapshot(),
            elevation: i.elevation.clone(),
            rate: i.rate.clone(),
            time: i.time,
            phase: i.phase,
        };
        // SAFETY: `*state` is NULL or a SavedState we allocated (FMI contract).
        unsafe {
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(saved)).cast();
            } else {
                *(*state).cast::<SavedState>() = saved;
            }
        }
        OK
    })
}

/// # Safety
/// FMI 3.0 contract: `state` is one of ours.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFMUState(inst: *mut c_void, state: *mut c_void) -> c_int {
    with(inst, |i| {
        if let Err(s) = state_support(i) {
            return s;
        }
        if state.is_null() {
            return i.fail(ERROR, "fmi3SetFMUState: NULL state");
        }
        // SAFETY: a SavedState we allocated.
        let s = unsafe { &*state.cast::<SavedState>() };
        if let Err(e) = i
            .vehicle
            .as_mut()
            .expect("checked")
            .restore_snapshot(&s.snapshot)
        {
            return i.fail(ERROR, &e.to_string());
        }
        i.elevation.clone_from(&s.elevation);
        i.rate.clone_from(&s.rate);
        i.time = s.time;
        i.phase = s.phase;
        match i.refresh() {
            Ok(()) => OK,
            Err(e) => i.fail(ERROR, &e.to_string()),
        }
    })
}

/// # Safety
/// FMI 3.0 contract.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeFMUState(inst: *mut c_void, state: *mut *mut c_void) -> c_int {
    with(inst, |_| {
        if !state.is_null() {
            // SAFETY: `*state` is NULL or a SavedState we allocated.
            unsafe {
                if !(*state).is_null() {
                    drop(Box::from_raw((*state).cast::<SavedState>()));
                }
                *state = std::ptr::null_mut();
            }
        }
        OK
    })
}

const MAGIC: &[u8; 8] = b"VBIFMUS1";

fn serialize(s: &SavedState) -> Vec<u8> {
    let mut b = MAGIC.to_vec();
    b.extend_from_slice(&s.time.to_le_bytes());
    b.push(match s.phase {
        Phase::Instantiated => 0,
        Phase::Initialization => 1,
        Phase::Step => 2,
        Phase::Terminated => 3,
    });
    b.extend_from_slice(&(s.elevation.len() as u64).to_le_bytes());
    for v in s.elevation.iter().chain(&s.rate) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b.extend(s.snapshot.to_bytes());
    b
}

fn deserialize(b: &[u8]) -> Option<SavedState> {
    if b.get(..8)? != MAGIC {
        return None;
    }
    let time = f64::from_le_bytes(b.get(8..16)?.try_into().ok()?);
    let phase = match *b.get(16)? {
        0 => Phase::Instantiated,
        1 => Phase::Initialization,
        2 => Phase::Step,
        _ => Phase::Terminated,
    };
    let n = usize::try_from(u64::from_le_bytes(b.get(17..25)?.try_into().ok()?)).ok()?;
    let f = |k: usize| -> Option<f64> {
        Some(f64::from_le_bytes(
            b.get(25 + 8 * k..33 + 8 * k)?.try_into().ok()?,
        ))
    };
    let elevation = (0..n).map(f).collect::<Option<Vec<_>>>()?;
    let rate = (n..n.checked_mul(2)?).map(f).collect::<Option<Vec<_>>>()?;
    let snapshot = VehicleSnapshot::from_bytes(b.get(n.checked_mul(16)?.checked_add(25)?..)?)?;
    Some(SavedState {
        snapshot,
        elevation,
        rate,
        time,
        phase,
    })
}

/// # Safety
/// FMI 3.0 contract.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    inst: *mut c_void,
    state: *mut c_void,
    size: *mut usize,
) -> c_int {
    with(inst, |i| {
        if state.is_null() || size.is_null() {
            return i.fail(ERROR, "fmi3SerializedFMUStateSize: NULL argument");
        }
        // SAFETY: our SavedState; size is an output argument.
        unsafe { *size = serialize(&*state.cast::<SavedState>()).len() };
        OK
    })
}

/// # Safety
/// FMI 3.0 contract: `bytes` has `size` bytes.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    inst: *mut c_void,
    state: *mut c_void,
    bytes: *mut u8,
    size: usize,
) -> c_int {
    with(inst, |i| {
        if state.is_null() || bytes.is_null() {
            return i.fail(ERROR, "fmi3SerializeFMUState: NULL argument");
        }
        // SAFETY: our SavedState.
        let b = serialize(unsafe { &*state.cast::<SavedState>() });
        if b.len() != size {
            return i.fail(
                ERROR,
                &format!("buffer of {size} bytes; the state needs {}", b.len()),
            );
        }
        // SAFETY: `bytes` has `size` bytes.
        unsafe { std::ptr::copy_nonoverlapping(b.as_ptr(), bytes, size) };
        OK
    })
}

/// # Safety
/// FMI 3.0 contract: `bytes` has `size` bytes; `state` points at a handle.
#[no_mangle]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    inst: *mut c_void,
    bytes: *const u8,
    size: usize,
    state: *mut *mut c_void,
) -> c_int {
    with(inst, |i| {
        if bytes.is_null() || state.is_null() {
            return i.fail(ERROR, "fmi3DeserializeFMUState: NULL argument");
        }
        // SAFETY: `bytes` has `size` bytes.
        let b = unsafe { std::slice::from_raw_parts(bytes, size) };
        let Some(s) = deserialize(b) else {
            return i.fail(ERROR, "not a serialized state of this FMU");
        };
        // SAFETY: `*state` is NULL or a SavedState we allocated.
        unsafe {
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(s)).cast();
            } else {
                *(*state).cast::<SavedState>() = s;
            }
        }
        OK
    })
}

/// The FMI 3.0 functions this FMU does not support: present (importers
/// resolve every symbol) and answering `fmi3Error`. Under the C calling
/// convention of x86-64 the extra arguments an importer passes are ignored.
macro_rules! unsupported {
    ($($name:ident),* $(,)?) => {
        $(
            /// Not supported by this FMU: returns `fmi3Error`.
            ///
            /// # Safety
            /// FMI 3.0 contract.
            #[no_mangle]
            pub unsafe extern "C" fn $name(_inst: *mut c_void) -> c_int {
                ERROR
            }
        )*
    };
}

unsupported!(
    fmi3EnterEventMode,
    fmi3GetFloat32,
    fmi3GetInt8,
    fmi3GetUInt8,
    fmi3GetInt16,
    fmi3GetUInt16,
    fmi3GetUInt32,
    fmi3GetInt64,
    fmi3GetUInt64,
    fmi3GetBoolean,
    fmi3GetString,
    fmi3GetBinary,
    fmi3GetClock,
    fmi3SetFloat32,
    fmi3SetInt8,
    fmi3SetUInt8,
    fmi3SetInt16,
    fmi3SetUInt16,
    fmi3SetInt32,
    fmi3SetUInt32,
    fmi3SetInt64,
    fmi3SetUInt64,
    fmi3SetBoolean,
    fmi3SetString,
    fmi3SetBinary,
    fmi3SetClock,
    fmi3GetNumberOfVariableDependencies,
    fmi3GetVariableDependencies,
    fmi3GetDirectionalDerivative,
    fmi3GetAdjointDerivative,
    fmi3EnterConfigurationMode,
    fmi3ExitConfigurationMode,
    fmi3GetIntervalDecimal,
    fmi3GetIntervalFraction,
    fmi3GetShiftDecimal,
    fmi3GetShiftFraction,
    fmi3SetIntervalDecimal,
    fmi3SetIntervalFraction,
    fmi3SetShiftDecimal,
    fmi3SetShiftFraction,
    fmi3EvaluateDiscreteStates,
    fmi3UpdateDiscreteStates,
    fmi3EnterContinuousTimeMode,
    fmi3CompletedIntegratorStep,
    fmi3SetTime,
    fmi3SetContinuousStates,
    fmi3GetContinuousStateDerivatives,
    fmi3GetEventIndicators,
    fmi3GetContinuousStates,
    fmi3GetNominalsOfContinuousStates,
    fmi3GetNumberOfEventIndicators,
    fmi3GetNumberOfContinuousStates,
    fmi3EnterStepMode,
    fmi3GetOutputDerivatives,
    fmi3ActivateModelPartition,
);

/// Model Exchange is not offered: returns NULL.
///
/// # Safety
/// FMI 3.0 contract.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange() -> *mut c_void {
    std::ptr::null_mut()
}

/// Scheduled Execution is not offered: returns NULL.
///
/// # Safety
/// FMI 3.0 contract.
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution() -> *mut c_void {
    std::ptr::null_mut()
}
