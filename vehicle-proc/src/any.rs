//! [`Vehicle`]: a built-in vehicle or a hosted FMU behind one slave.

use interfaces::{
    CoSimSlave, ContactLoads, DeckResponse, SlaveError, SlaveState, StepOutcome, Ticks,
    VehicleConfig, VehicleInfo, VehicleModel,
};

use crate::{BuildError, BuiltinVehicle, FmuVehicle};

/// The vehicle slave of any `[vehicle] model`.
#[derive(Debug)]
pub enum Vehicle {
    /// A built-in model.
    Builtin(Box<BuiltinVehicle>),
    /// `model = "fmu"`.
    Fmu(Box<FmuVehicle>),
}

impl Vehicle {
    /// Instantiates the model `config.model` names.
    pub fn new(config: &VehicleConfig) -> Result<Self, BuildError> {
        Ok(match config.model {
            VehicleModel::Fmu(_) => Self::Fmu(Box::new(FmuVehicle::new(config)?)),
            _ => Self::Builtin(Box::new(BuiltinVehicle::new(config)?)),
        })
    }

    fn slave(
        &mut self,
    ) -> &mut dyn CoSimSlave<Input = DeckResponse, Output = ContactLoads, Info = VehicleInfo> {
        match self {
            Self::Builtin(v) => v.as_mut(),
            Self::Fmu(v) => v.as_mut(),
        }
    }
}

impl CoSimSlave for Vehicle {
    type Input = DeckResponse;
    type Output = ContactLoads;
    type Info = VehicleInfo;

    fn info(&self) -> &VehicleInfo {
        match self {
            Self::Builtin(v) => v.info(),
            Self::Fmu(v) => v.info(),
        }
    }

    fn state(&self) -> SlaveState {
        match self {
            Self::Builtin(v) => v.state(),
            Self::Fmu(v) => v.state(),
        }
    }

    fn enter_initialization_mode(&mut self, start: Ticks) -> Result<StepOutcome, SlaveError> {
        self.slave().enter_initialization_mode(start)
    }

    fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
        self.slave().exit_initialization_mode()
    }

    fn set_inputs(&mut self, input: &DeckResponse) -> Result<(), SlaveError> {
        self.slave().set_inputs(input)
    }

    fn get_outputs(&mut self, out: &mut ContactLoads) -> Result<(), SlaveError> {
        self.slave().get_outputs(out)
    }

    fn do_step(&mut self, current: Ticks, step: Ticks) -> Result<StepOutcome, SlaveError> {
        self.slave().do_step(current, step)
    }

    fn save_state(&mut self) -> Result<(), SlaveError> {
        self.slave().save_state()
    }

    fn restore_state(&mut self) -> Result<(), SlaveError> {
        self.slave().restore_state()
    }

    fn terminate(&mut self) -> Result<(), SlaveError> {
        self.slave().terminate()
    }
}
