//! One module per subcommand.

pub mod analyze;
pub mod bag;
pub mod experiment;
pub mod train;
