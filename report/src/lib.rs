//! What a run leaves behind: CSV files, summary JSON and PNG plots.

pub mod batch_channel;
pub mod cue;
pub mod decimate;
pub mod flight;
pub mod log;
pub mod paper;
pub mod plots;
pub mod run_plots;
pub mod scores;
