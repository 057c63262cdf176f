//! Atomic file writes: write to a temporary name beside the target, then rename, so an interrupted
//! run never leaves a half-written file under the final name. (The implementation lives with the
//! image writers in `posebench-predictor::files`, which the external-process protocol also needs.)

pub use posebench_predictor::files::write_atomic;
