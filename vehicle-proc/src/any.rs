//! [`Vehicle`]: a built-in vehicle or a hosted FMU behind one slave.

use interfaces::{ContactLoads, DeckResponse, VehicleConfig, VehicleDescription};

use crate::params::VehicleModel;
use crate::setup::VehicleSetup;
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
    /// Instantiates the model the `[vehicle]` table of `config` names.
    pub fn new(config: &VehicleConfig) -> Result<Self, BuildError> {
        let setup = VehicleSetup::parse(config)?;
        Ok(match setup.model {
            VehicleModel::Fmu(_) => Self::Fmu(Box::new(FmuVehicle::with_setup(config, &setup)?)),
            _ => {
                let road = crate::road::build_road(&setup.road, config.path_m)?;
                Self::Builtin(Box::new(BuiltinVehicle::with_setup(config, &setup, road)?))
            }
        })
    }
}

interfaces::delegate_slave!(Vehicle { Builtin, Fmu }: DeckResponse => ContactLoads, VehicleDescription);
