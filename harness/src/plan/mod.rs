//! What a run will do, before it runs: the suite read and resolved ([`suite`]) and the arguments
//! with their own syntax ([`args`]).

pub mod args;
pub mod suite;
