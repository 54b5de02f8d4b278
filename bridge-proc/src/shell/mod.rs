//! Shell bridge decks: the flat shell element, the assembled shell model, the
//! generators (box girder, slab on girders) and the plate test models.

pub mod deck;
pub mod element;
pub mod generate;
pub mod labels;
pub mod model;
pub mod params;
pub mod plate;

pub use element::{ShellElement, ShellSection};
pub use model::{Part, ShellBuilder, ShellModel};
