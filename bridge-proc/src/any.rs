//! [`Bridge`]: whichever bridge model the parameters describe, behind one slave.

use interfaces::{BridgeConfig, BridgeDescription, ContactLoads, DeckResponse};

use crate::params::BridgeKind;
use crate::setup::BridgeSetup;
use crate::{BeamBridge, BuildError, DeckBridge, ShellBridge};

/// The bridge slave of any `[bridge] model`.
#[derive(Debug)]
pub enum Bridge {
    /// `model = "beam"`.
    Beam(Box<BeamBridge>),
    /// `model = "grillage"` or `"imported-modes"`.
    Deck(Box<DeckBridge>),
    /// `model = "box-girder"` or `"slab-on-girder"`.
    Shell(Box<ShellBridge>),
}

impl Bridge {
    /// Instantiates the model the `[bridge]` table of `config` names.
    pub fn new(config: &BridgeConfig) -> Result<Self, BuildError> {
        let setup = BridgeSetup::parse(config)?;
        Ok(match setup.params.model {
            BridgeKind::Beam => Self::Beam(Box::new(BeamBridge::with_setup(&setup, config)?)),
            BridgeKind::Grillage | BridgeKind::ImportedModes => {
                Self::Deck(Box::new(DeckBridge::with_setup(&setup, config)?))
            }
            BridgeKind::BoxGirder | BridgeKind::SlabOnGirder => {
                Self::Shell(Box::new(ShellBridge::with_setup(&setup, config)?))
            }
        })
    }

    /// The modal model of this bridge — frequencies, damping and
    /// mass-normalised shapes on the deck grid (the layout `model =
    /// "imported-modes"` reads) — if it is integrated modally.
    #[must_use]
    pub fn modal_deck(&self) -> Option<crate::imported::ModalDeck> {
        match self {
            Bridge::Beam(b) => Some(b.modal_deck()),
            Bridge::Deck(d) => d.modal_deck(),
            Bridge::Shell(s) => s.modal_deck(),
        }
    }
}

interfaces::delegate_slave!(Bridge { Beam, Deck, Shell }: ContactLoads => DeckResponse, BridgeDescription);
