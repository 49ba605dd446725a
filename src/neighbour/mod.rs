//! Neighbour search: linked cells ([`cells`]) feeding Verlet lists with a skin
//! ([`verlet`]), and a brute-force oracle ([`brute`]) that debug runs and tests check the
//! lists against.
//!
//! A list holds every pair closer than r_i + r_j + skin at build time; it stays valid until
//! some particle has moved more than skin/2 since then, which the block checks every step.
pub mod brute;
pub mod cells;
pub mod verlet;

pub use cells::CellGrid;
pub use verlet::PairList;
