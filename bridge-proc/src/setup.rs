//! The bridge partition's table, parsed and validated: what a
//! [`BridgeConfig`] means to this partition.
//!
//! The orchestrator hands over the raw `[bridge]` table; [`BridgeSetup::parse`]
//! turns it into [`BridgeParams`], checks every range (errors name the dotted
//! key and the allowed range), resolves a relative `modal_file` against the
//! scenario's directory and applies the configuration's `quasi_static`
//! request. [`describe`] gives the bridge's description without the
//! eigen-solve.

use interfaces::{validation::parse_table, BridgeConfig, BridgeDescription, Tables};

use crate::params::{BridgeKind, BridgeParams, BridgeSolver};
use crate::slave::BuildError;

/// The bridge parameters of one configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct BridgeSetup {
    /// The parameters: `modal_file` resolved, `solver = static` for a
    /// quasi-static configuration of an FE model.
    pub params: BridgeParams,
    /// The table as understood (defaults filled in, paths as written).
    pub tables: Tables,
    /// The configuration asks for the quasi-static response.
    pub quasi_static: bool,
}

impl BridgeSetup {
    /// Parses and validates the `[bridge]` table of `config`.
    pub fn parse(config: &BridgeConfig) -> Result<Self, BuildError> {
        let mut params = parse_table::<BridgeParams>("bridge", config.table("bridge"))
            .map_err(|e| BuildError::Invalid(vec![e]))?;
        let errors = params.validate();
        if !errors.is_empty() {
            return Err(BuildError::Invalid(errors));
        }
        let mut tables = Tables::new();
        tables.insert(
            "bridge".into(),
            serde_json::to_value(&params).expect("parameters serialise"),
        );
        if let Some(f) = &params.modal_file {
            params.modal_file = Some(config.resolve(f).to_string_lossy().into_owned());
        }
        // An imported modal model has no stiffness matrix: its quasi-static
        // response is the modal one, qⱼ = φⱼᵀF/ωⱼ² (the modal integrator's).
        if config.quasi_static && params.model != BridgeKind::ImportedModes {
            params.solver = BridgeSolver::Static;
        }
        Ok(Self {
            params,
            tables,
            quasi_static: config.quasi_static,
        })
    }
}

/// The description of the bridge `config` configures, without instantiating
/// it: the geometry, lines, monitors and DOF count; the frequencies and mode
/// types (which need the eigen-solve) are empty.
pub fn describe(config: &BridgeConfig) -> Result<BridgeDescription, BuildError> {
    let setup = BridgeSetup::parse(config)?;
    match setup.params.model {
        BridgeKind::Beam => crate::BeamBridge::describe(&setup, config),
        BridgeKind::Grillage | BridgeKind::ImportedModes => {
            crate::DeckBridge::describe(&setup, config)
        }
        BridgeKind::BoxGirder | BridgeKind::SlabOnGirder => {
            crate::ShellBridge::describe(&setup, config)
        }
    }
}
