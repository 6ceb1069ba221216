//! One module per subcommand.

pub mod dataset;
pub mod kernel;
pub mod linearize;
pub mod margin;
pub mod nm;
pub mod nm_neural;
pub mod simulate;
pub mod table;
pub mod train;
pub mod train_control_kernel;
