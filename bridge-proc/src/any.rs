//! [`Bridge`]: whichever bridge model the parameters describe, behind one slave.

use interfaces::{BridgeConfig, BridgeInfo, BridgeKind, ContactLoads, DeckResponse};

use crate::{BeamBridge, BuildError, DeckBridge};

/// The bridge slave of any `[bridge] model`.
#[derive(Debug)]
pub enum Bridge {
    /// `model = "beam"`.
    Beam(Box<BeamBridge>),
    /// `model = "grillage"` or `"imported-modes"`.
    Deck(Box<DeckBridge>),
}

impl Bridge {
    /// Instantiates the model `config.params.model` names.
    pub fn new(config: &BridgeConfig) -> Result<Self, BuildError> {
        Ok(match config.params.model {
            BridgeKind::Beam => Self::Beam(Box::new(BeamBridge::new(config)?)),
            BridgeKind::Grillage | BridgeKind::ImportedModes => {
                Self::Deck(Box::new(DeckBridge::new(config)?))
            }
        })
    }
}

interfaces::delegate_slave!(Bridge { Beam, Deck }: ContactLoads => DeckResponse, BridgeInfo);
