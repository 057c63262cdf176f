//! Files in and out besides the run folder: JSON input read into validated types ([`input`]), the
//! `posebench score` job ([`score`]), BOP19 results ([`bop_results`]), and the BOP and Omni6DPose
//! exports of a run's scenes ([`export`]).

pub mod bop_results;
pub mod export;
pub mod input;
pub mod score;
