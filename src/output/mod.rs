//! Output: VTK series for ParaView ([`vtk`], with the walls drawn by `wall_mesh`),
//! statistics CSV ([`stats`], its energies summed independently of the decomposition by
//! [`exact_sum`]) and the final particle state ([`final_state`]).
pub mod chart;
pub mod exact_sum;
pub mod final_state;
mod polydata;
pub mod stats;
pub mod vtk;
mod wall_mesh;

pub use exact_sum::ExactSum;
pub use final_state::{FinalParticle, FinalState};
pub use stats::{ColumnNames, StatsRow, StatsWriter};
pub use vtk::{SeriesEntry, VtkSeries};
