//! Subcommands of the `armcmm` binary.

mod fk;
mod node;

use clap::{Parser, Subcommand};

/// Calibration and coordinates for articulated-arm CMMs (metres, radians).
#[derive(Parser)]
#[command(name = "armcmm", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Forward kinematics: joint readings CSV in, probe positions `x,y,z` (m) out.
    Fk(fk::Args),
    /// The ROS 2 node: joint_states in, probe/position, /tf and /diagnostics out.
    Node(node::Args),
}

/// Parses the command line and runs the subcommand.
pub fn run() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Fk(args) => fk::run(args),
        Command::Node(args) => node::run(args),
    }
}
