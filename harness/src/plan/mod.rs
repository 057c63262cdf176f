//! What a run will do, before it runs: the suite read and resolved ([`suite`]) and the arguments
//! with their own syntax ([`args`]), and the predictor built through the registry ([`predictor`]), the typed `config.resolved.toml` ([`resolved`]), and a sequence suite's `[sequence]` ([`sequence`]).

pub mod args;
pub mod predictor;
pub mod resolved;
pub mod sequence;
pub mod suite;
