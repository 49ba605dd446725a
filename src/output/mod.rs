//! Output: VTK series for ParaView ([`vtk`]), statistics CSV ([`stats`]) and the final
//! particle state ([`final_state`]).
pub mod chart;
pub mod final_state;
pub mod stats;
pub mod vtk;

pub use final_state::FinalState;
pub use stats::{StatsRow, StatsWriter};
pub use vtk::VtkSeries;
