//! `armcmm fk`: probe positions for joint readings.

use anyhow::Context;
use armcmm::{csv, model};
use std::io::{BufRead, BufWriter, Write};
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// Calibration (or nominal geometry) file, YAML.
    #[arg(long)]
    params: PathBuf,
    /// CSV with header theta0,theta1,alpha1,theta2,alpha2,theta3 (rad); stdin if absent.
    joints: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let cal = super::read_geometry(&args.params, "--params")?;
    let (reader, name): (Box<dyn BufRead>, String) = match &args.joints {
        Some(p) => (
            Box::new(std::io::BufReader::new(
                std::fs::File::open(p).with_context(|| format!("{}: cannot open", p.display()))?,
            )),
            p.display().to_string(),
        ),
        None => (Box::new(std::io::stdin().lock()), "<stdin>".to_string()),
    };
    let rows = csv::read_joints(reader, &name)?;
    let stdout = std::io::stdout().lock();
    let mut out = BufWriter::new(stdout);
    writeln!(out, "x,y,z")?;
    for q in &rows {
        let p = model::position(&cal.params, q);
        writeln!(out, "{:?},{:?},{:?}", p.x, p.y, p.z)?;
    }
    out.flush()?;
    Ok(())
}
