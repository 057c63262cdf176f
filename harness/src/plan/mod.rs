//! What a run will do, before it runs: the suite read and resolved ([`suite`]) and the arguments
//! with their own syntax ([`args`]), and the predictor built through the registry ([`predictor`]), and the typed `config.resolved.toml` ([`resolved`]).

pub mod args;
pub mod predictor;
pub mod resolved;
pub mod suite;
