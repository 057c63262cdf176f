//! One module per subcommand.

pub mod assets;
pub mod compare;
pub mod export;
pub mod merge;
pub mod poses;
pub mod predictors;
pub mod run;
pub mod scenes;
pub mod score;
pub mod sensors;
pub mod train;
