//! `armcmm urdf`: the arm of a calibration file as URDF (robot_state_publisher, RViz).

use armcmm::live::config;
use armcmm::ros::args::ParamValue;
use armcmm::urdf::{to_urdf, UrdfNames};
use std::io::Write;
use std::path::PathBuf;

#[derive(clap::Args)]
#[command(
    after_help = "The names match the node's parameters (base_frame, probe_frame, joint_names), \
so the URDF drives robot_state_publisher from the same joint_states the node reads. \
The node publishes the same URDF on robot_description."
)]
pub struct Args {
    /// Calibration (or nominal geometry) file, YAML.
    #[arg(long)]
    params: PathBuf,
    /// Where to write the URDF (atomically); stdout if absent.
    #[arg(long)]
    output: Option<PathBuf>,
    /// Root link [default: the node's base_frame default, base_link].
    #[arg(long)]
    base_frame: Option<String>,
    /// Last link, at the probe tip [default: the node's probe_frame default, probe].
    #[arg(long)]
    probe_frame: Option<String>,
    /// The six joint names in encoder order, comma-separated [default: theta0,theta1,alpha1,theta2,alpha2,theta3].
    #[arg(long, value_delimiter = ',')]
    joint_names: Option<Vec<String>>,
    /// Robot name [default: the file's arm_id, else armcmm].
    #[arg(long)]
    robot_name: Option<String>,
}

/// The node's default for a string parameter.
fn default_string(name: &str) -> String {
    match config::declared().into_iter().find(|(n, _)| *n == name) {
        Some((_, ParamValue::String(s))) => s,
        _ => String::new(),
    }
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let cal = super::read_geometry(&a.params, "--params")?;
    let joint_names = a.joint_names.unwrap_or_else(|| {
        match config::declared()
            .into_iter()
            .find(|(n, _)| *n == "joint_names")
        {
            Some((_, ParamValue::StringArray(v))) => v,
            _ => armcmm::JOINT_NAMES.iter().map(|s| s.to_string()).collect(),
        }
    });
    let names = UrdfNames {
        robot: a
            .robot_name
            .unwrap_or_else(|| armcmm::urdf::robot_name(&cal)),
        base_frame: a.base_frame.unwrap_or_else(|| default_string("base_frame")),
        probe_frame: a
            .probe_frame
            .unwrap_or_else(|| default_string("probe_frame")),
        joint_names,
    };
    let text = to_urdf(
        &cal.params,
        &cal.limits(),
        &names,
        &a.params.display().to_string(),
    )?;
    match &a.output {
        Some(path) => {
            armcmm::calfile::write_atomic(path, text.as_bytes())?;
            eprintln!("wrote {}", path.display());
        }
        None => std::io::stdout().lock().write_all(text.as_bytes())?,
    }
    Ok(())
}
