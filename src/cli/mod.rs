//! Subcommands of the `armcmm` binary.

mod bag_info;
mod calibrate;
#[cfg(feature = "node")]
mod demo;
mod evaluate;
mod fk;
#[cfg(feature = "node")]
mod node;
mod paper_table;
mod points;
mod provenance;
mod replay;
mod report_svg;
mod simulate;
mod urdf;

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
    /// Record a simulated arm session (joint states + tracker readings) into a bag, with its truth.
    Simulate(simulate::Args),
    /// Topics, types, message counts and time span of a bag.
    BagInfo(bag_info::Args),
    /// Every JointState of a bag through the model -> PointStamped (same stamps), or a summary.
    Replay(replay::Args),
    /// Control points paired from a bag, as CSV on stdout (pairing report on stderr).
    Points(points::Args),
    /// A geometry's error on a session's control points (vs the reference; vs the truth if given).
    Evaluate(evaluate::Args),
    #[cfg(feature = "node")]
    /// The ROS 2 node: joint_states in, probe/position, /tf and /diagnostics out.
    Node(node::Args),
    #[cfg(feature = "node")]
    /// A simulated arm publishing joint_states and reference_point live over DDS.
    Demo(demo::Args),
    /// Calibrate: a nominal geometry and control points in, a calibrated geometry out.
    Calibrate(calibrate::Args),
    /// The paper's Table 1 reproduced on a simulated arm, beside the default method.
    PaperTable(paper_table::Args),
    /// The arm of a calibration file as URDF (robot_state_publisher, RViz).
    Urdf(urdf::Args),
}

/// Parses the command line and runs the subcommand.
pub fn run() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Fk(args) => fk::run(args),
        Command::Simulate(args) => simulate::run(args),
        Command::BagInfo(args) => bag_info::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Points(args) => points::run(args),
        Command::Evaluate(args) => evaluate::run(args),
        #[cfg(feature = "node")]
        Command::Node(args) => node::run(args),
        #[cfg(feature = "node")]
        Command::Demo(args) => demo::run(args),
        Command::Calibrate(args) => calibrate::run(args),
        Command::PaperTable(args) => paper_table::run(args),
        Command::Urdf(args) => urdf::run(args),
    }
}
