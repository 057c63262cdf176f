//! One module per subcommand.

pub mod assets;
pub mod scenes;
pub mod score;
