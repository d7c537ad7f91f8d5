//! One module per subcommand.

pub mod bag;
pub mod experiment;
pub mod train;
