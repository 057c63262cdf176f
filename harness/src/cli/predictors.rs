//! `posebench predictors`: list predictor ids.

use posebench_predictor::registry;
use std::process::ExitCode;

pub fn run() -> anyhow::Result<ExitCode> {
    let reg = registry();
    let width = reg.keys().map(|id| id.len()).max().unwrap_or(0);
    for (id, e) in reg {
        println!("{id:<width$}  {}", e.description);
    }
    Ok(ExitCode::SUCCESS)
}
