//! [`Vehicle`]: a built-in vehicle or a hosted FMU behind one slave.

use interfaces::{ContactLoads, DeckResponse, VehicleConfig, VehicleInfo, VehicleModel};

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
}

interfaces::delegate_slave!(Vehicle { Builtin, Fmu }: DeckResponse => ContactLoads, VehicleInfo);
