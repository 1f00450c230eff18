//! `recorder-proc`: the recorder of a swarm run, as its own process. The orchestrator normally
//! starts it itself (`orchestrator recorder …`, for `run --record` or `--live`); this binary runs
//! the same code stand-alone.

use anyhow::Context;
use clap::Parser;

#[derive(Parser)]
#[command(version, about = "The recorder of a swarm run on the iceoryx2 bus")]
struct Cli {
    #[command(flatten)]
    recorder: recorder_proc::process::RecorderArgs,
}

fn main() -> anyhow::Result<std::process::ExitCode> {
    bus::logging::init(bus::logging::CHILD_DEFAULT);
    let cli = Cli::parse();
    let ending = recorder_proc::process::run(&cli.recorder).context("recorder")?;
    Ok(std::process::ExitCode::from(ending.exit_code()))
}
