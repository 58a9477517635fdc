//! The optimizers, behind one ask/tell interface. The run loop asks for the
//! points to cost, costs them (or rejects them as infeasible) and tells the
//! optimizer what came back; it never learns which algorithm runs.
//!
//! Adding an optimizer: its file here, implementing [`Optimizer`] and
//! [`Algorithm`], and one line in the list below.

#[macro_use]
mod registry;
pub mod benchmark;
mod interface;
#[cfg(test)]
pub(crate) mod test_problems;

pub use interface::{
    best_index, optimizer_rng, standard_normal, Algorithm, Fitness, Generations, Member, Optimizer, Point, SearchBox,
    Start,
};
pub use registry::{parse_settings, SettingsTable};

optimizers! {
    De => de::DifferentialEvolution,
    Ga => ga::GeneticAlgorithm,
    Jde => jde::Jde,
    Shade => shade::Shade,
    Lshade => lshade::Lshade,
    Cmaes => cmaes::Cmaes,
}
