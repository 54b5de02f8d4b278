//! The FMU's shared library and one instance of it: the `fmi` crate's raw
//! `Fmi3Binding` (FMI 3.0 C types) called directly — including
//! `fmi3GetFMUState`/`fmi3SetFMUState`, which iterative coupling needs and
//! which `fmi`'s safe wrapper does not offer.

use std::ffi::{c_char, c_void, CString};

use fmi::fmi3::binding::{self as b, Fmi3Binding};
use interfaces::{SlaveError, StepOutcome};

use super::description::Opened;
use crate::slave::BuildError;

pub(crate) fn status(s: b::fmi3Status, call: &str) -> Result<StepOutcome, SlaveError> {
    match s {
        b::fmi3Status_fmi3OK => Ok(StepOutcome::Ok),
        b::fmi3Status_fmi3Warning => Ok(StepOutcome::Warning(format!("{call}: fmi3Warning"))),
        b::fmi3Status_fmi3Discard => Err(SlaveError::Discard(format!("{call}: fmi3Discard"))),
        b::fmi3Status_fmi3Error => Err(SlaveError::Fatal(format!("{call}: fmi3Error"))),
        _ => Err(SlaveError::Fatal(format!("{call}: fmi3Fatal"))),
    }
}

/// Forwards the FMU's log messages to `tracing` (target `fmu`), at the level
/// of their status: errors and fatal as errors, warnings and discards as
/// warnings, the rest as information. In a `vehicle-proc` process they go to
/// its stderr, which the orchestrator forwards into its own log.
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
    let (category, message) = (s(category), s(message));
    if status >= b::fmi3Status_fmi3Error {
        tracing::error!(target: "fmu", "[{category}] {message}");
    } else if status >= b::fmi3Status_fmi3Warning {
        tracing::warn!(target: "fmu", "[{category}] {message}");
    } else {
        tracing::info!(target: "fmu", "[{category}] {message}");
    }
}

/// The FMU's library and one instance of it.
pub(crate) struct Loaded {
    pub(crate) binding: Fmi3Binding,
    pub(crate) instance: b::fmi3Instance,
    pub(crate) state: b::fmi3FMUState,
}

impl std::fmt::Debug for Loaded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Loaded")
            .field("instance", &self.instance)
            .finish()
    }
}

/// FMU instances alive in this process: a process serving a batch of runs
/// holds one per run, which an FMU with `canBeInstantiatedOnlyOncePerProcess`
/// forbids (its second instance is refused; the orchestrator then runs that
/// run in a process of its own).
static LIVE_INSTANCES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

impl Drop for Loaded {
    fn drop(&mut self) {
        LIVE_INSTANCES.fetch_sub(1, std::sync::atomic::Ordering::Relaxed);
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
    pub(crate) fn instantiate(
        fmu: &Opened,
        name: &str,
        logging_on: bool,
    ) -> Result<Self, BuildError> {
        let d = &fmu.description;
        if d.capabilities.can_be_instantiated_only_once_per_process
            && LIVE_INSTANCES.load(std::sync::atomic::Ordering::Relaxed) > 0
        {
            return Err(BuildError::Fmu(
                "the FMU says canBeInstantiatedOnlyOncePerProcess = true and this process \
                 already hosts an instance (a batch of runs); run it in a process of its own"
                    .into(),
            ));
        }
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
        if d.capabilities.can_get_and_set_fmu_state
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
                logging_on,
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
            return Err(BuildError::Fmu(if logging_on {
                "fmi3InstantiateCoSimulation returned NULL (the FMU's log messages, if it wrote any, are above)".into()
            } else {
                "fmi3InstantiateCoSimulation returned NULL (set vehicle.logging = true to see the FMU's log)".into()
            }));
        }
        LIVE_INSTANCES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        Ok(Self {
            binding,
            instance,
            state: std::ptr::null_mut(),
        })
    }

    pub(crate) fn set(&self, vrs: &[u32], values: &[f64]) -> Result<(), SlaveError> {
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

    pub(crate) fn get(&self, vrs: &[u32], values: &mut [f64]) -> Result<(), SlaveError> {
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

    /// `fmi3Reset`: back to the state right after instantiation (parameters at
    /// their start values). `None` if the library does not export it.
    pub(crate) fn reset(&self) -> Option<Result<StepOutcome, SlaveError>> {
        if self.binding.fmi3Reset.is_err() {
            return None;
        }
        // SAFETY: our instance.
        let s = unsafe { self.binding.fmi3Reset(self.instance) };
        Some(status(s, "fmi3Reset"))
    }

    pub(crate) fn enter_initialization(&self, start: f64) -> Result<StepOutcome, SlaveError> {
        // SAFETY: our instance.
        let s = unsafe {
            self.binding
                .fmi3EnterInitializationMode(self.instance, false, 0.0, start, false, 0.0)
        };
        status(s, "fmi3EnterInitializationMode")
    }
}
