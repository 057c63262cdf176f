//! `posebench predictors`: list predictor ids.

use posebench_predictor::registry;
use std::process::ExitCode;

pub fn run() -> anyhow::Result<ExitCode> {
    for (id, e) in registry() {
        println!("{id:<12} {}", e.description);
    }
    Ok(ExitCode::SUCCESS)
}
