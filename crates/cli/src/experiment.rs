//! `lightmesh experiment`: measurements that compare the methods.

use clap::Subcommand;

use crate::CliError;

#[derive(Subcommand)]
pub enum Experiment {
    /// The paper's cost model, measured (not yet written).
    CostModel,
}

pub fn run(e: Experiment) -> Result<(), CliError> {
    match e {
        Experiment::CostModel => Err(CliError::Other(anyhow::anyhow!(
            "experiment cost-model is not written yet"
        ))),
    }
}
