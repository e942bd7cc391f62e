//! Subcommands of the `armcmm` binary.

mod calibrate;
mod demo;
mod fk;
mod node;
mod paper_table;
mod report_svg;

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
    /// A simulated arm publishing joint_states and reference_point live over DDS.
    Demo(demo::Args),
    /// Calibrate: a nominal geometry and control points in, a calibrated geometry out.
    Calibrate(calibrate::Args),
    /// The paper's Table 1 reproduced on a simulated arm, beside the default method.
    PaperTable(paper_table::Args),
}

/// Parses the command line and runs the subcommand.
pub fn run() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Fk(args) => fk::run(args),
        Command::Node(args) => node::run(args),
        Command::Demo(args) => demo::run(args),
        Command::Calibrate(args) => calibrate::run(args),
        Command::PaperTable(args) => paper_table::run(args),
    }
}
