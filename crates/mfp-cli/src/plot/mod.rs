//! `mfp-cli plot`: one tick of a replay output as a PNG — agents, histories, predicted modes
//! (alpha by probability), 2-sigma ellipses, and the true future when the log has it.
//!
//! [`tick`] reads (the tick, the true futures), [`view`] decides what is shown where, [`frame`]
//! draws with [`clip`]ped lines, the [`legend`] and the [`style`]'s fonts and colours; [`run`](mod@run)
//! puts the steps together.

pub mod clip;
pub mod frame;
pub mod legend;
pub mod run;
pub mod style;
pub mod tick;
pub mod view;

pub use clip::{polyline, Chart, Clip};
pub use run::{run, run_with, PlotOptions};
pub use style::font;
pub use view::{MAX_COORD, MAX_SIDE, MIN_SIDE};
