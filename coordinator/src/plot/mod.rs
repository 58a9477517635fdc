//! SVG figures (plotters): cost histories, optimizers compared over seeds,
//! and the arm moving with its error at the destination. Every figure
//! labels its cost axis with its own nice ticks (log only past a factor of
//! ten), counts with integers, keeps its legend beside the plot and its
//! text at 12 px or more; [`inspect`] reads them back.

mod arm;
mod axis;
mod chain_arm;
mod comparison;
mod frame;
mod history;
pub mod inspect;

pub use arm::{arm_motion, arm_motion_svg, destination_spread, DestinationSpread};
pub use axis::{count_ticks, linear_ticks, log_ticks, CostAxis, Scale, Tick};
pub use comparison::{
    comparison_svg, optimizer_comparison, optimizer_comparison_svg, seed_quartiles, Abscissa, OptimizerRuns,
};
pub(crate) use frame::write_svg;
pub use frame::{CountAxis, LegendEntry, Mark, PALETTE};
pub use history::{cost_history, cost_history_svg, run_history, run_series, run_title, Series};
