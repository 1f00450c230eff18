//! `robot-proc`: one robot of a swarm run, as its own process. The orchestrator normally starts
//! robots itself (`orchestrator robot …`); this binary runs the same code stand-alone.

use anyhow::Context;
use clap::Parser;

#[derive(Parser)]
#[command(version, about = "One robot of a swarm run on the iceoryx2 bus")]
struct Cli {
    #[command(flatten)]
    robot: robot_proc::process::RobotArgs,
}

fn main() -> anyhow::Result<std::process::ExitCode> {
    bus::logging::init(bus::logging::CHILD_DEFAULT);
    let cli = Cli::parse();
    let ending =
        robot_proc::process::run(&cli.robot).with_context(|| format!("robot {}", cli.robot.id))?;
    Ok(std::process::ExitCode::from(ending.exit_code()))
}
