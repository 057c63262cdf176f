//! Atomic file writes: write to a temporary name beside the target, then rename, so an interrupted
//! run never leaves a half-written file under the final name. (The implementation lives with the
//! image writers in `posebench-predictor::files`, which the external-process protocol also needs.)

pub use posebench_predictor::files::write_atomic;

/// Pretty JSON of `value` with every object's keys sorted (through a `serde_json::Value`, whose maps
/// are sorted): the form of `metrics.json` and `manifest.json` whatever the field order of the types.
pub fn sorted_pretty_json<T: serde::Serialize>(value: &T) -> serde_json::Result<Vec<u8>> {
    serde_json::to_vec_pretty(&serde_json::to_value(value)?)
}
