//! `render`: pictures of episodes.

use std::error::Error;
use std::process::ExitCode;

/// What to render.
#[derive(clap::Subcommand)]
pub enum Render {}

pub fn run(r: Render) -> Result<ExitCode, Box<dyn Error>> {
    match r {}
}
