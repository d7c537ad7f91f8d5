//! One module per subcommand.

pub mod bag;
pub mod train;
