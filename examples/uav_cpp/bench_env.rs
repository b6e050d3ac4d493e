//! `bench env`: environment steps per second.

use std::error::Error;
use std::process::ExitCode;

/// Arguments of `bench env`.
#[derive(clap::Args)]
pub struct Args {}

pub fn run(_args: Args) -> Result<ExitCode, Box<dyn Error>> {
    Ok(ExitCode::SUCCESS)
}
