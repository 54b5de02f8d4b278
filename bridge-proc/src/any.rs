//! [`Bridge`]: whichever bridge model the parameters describe, behind one slave.

use interfaces::{
    BridgeConfig, BridgeInfo, BridgeKind, CoSimSlave, ContactLoads, DeckResponse, SlaveError,
    SlaveState, StepOutcome, Ticks,
};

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

    fn slave(
        &mut self,
    ) -> &mut dyn CoSimSlave<Input = ContactLoads, Output = DeckResponse, Info = BridgeInfo> {
        match self {
            Self::Beam(b) => b.as_mut(),
            Self::Deck(d) => d.as_mut(),
        }
    }
}

impl CoSimSlave for Bridge {
    type Input = ContactLoads;
    type Output = DeckResponse;
    type Info = BridgeInfo;

    fn info(&self) -> &BridgeInfo {
        match self {
            Self::Beam(b) => b.info(),
            Self::Deck(d) => d.info(),
        }
    }

    fn state(&self) -> SlaveState {
        match self {
            Self::Beam(b) => b.state(),
            Self::Deck(d) => d.state(),
        }
    }

    fn enter_initialization_mode(&mut self, start: Ticks) -> Result<StepOutcome, SlaveError> {
        self.slave().enter_initialization_mode(start)
    }

    fn exit_initialization_mode(&mut self) -> Result<StepOutcome, SlaveError> {
        self.slave().exit_initialization_mode()
    }

    fn set_inputs(&mut self, input: &ContactLoads) -> Result<(), SlaveError> {
        self.slave().set_inputs(input)
    }

    fn get_outputs(&mut self, out: &mut DeckResponse) -> Result<(), SlaveError> {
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
