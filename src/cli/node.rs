//! `armcmm node`: the ROS 2 node (see `src/node/`).

#[derive(clap::Args)]
#[command(
    after_help = "ROS arguments: --ros-args [-r from:=to] [-r __ns:=/ns] [-r __node:=name] \
[-p name:=value] [--params-file FILE] [--log-level LEVEL]. \
Required parameter: calibration_file. ROS_DOMAIN_ID selects the DDS domain."
)]
pub struct Args {
    /// `--ros-args ...` (ROS 2 conventions).
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    ros_args: Vec<String>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    crate::node::run(args.ros_args)
}
