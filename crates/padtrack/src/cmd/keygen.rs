//! `padtrack keygen --out FILE [--force]`: a new pre-shared key for the
//! robot link and the pose datagrams (docs/protocol.md): 32 bytes from the
//! operating system's random number generator, written as hex to a new
//! file with mode 0600. An existing file is kept unless `--force`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use padtrack_protocol::key::LinkKey;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The key file to create (mode 0600).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Replace the file if it exists (atomically, mode 0600).
    #[arg(long)]
    force: bool,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let key = LinkKey::generate()?;
    key.write_new(&args.out, args.force).context("--out")?;
    outln!(
        "padtrack keygen: new key in {} (mode 0600, key id {}); give it to the robots, the daemon (--link-key) and the controller",
        args.out.display(),
        key.id()
    );
    Ok(ExitCode::SUCCESS)
}
