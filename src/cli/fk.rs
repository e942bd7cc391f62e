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
    /// Joints CSV (as above) whose positions are printed with their standard
    /// uncertainties: x,y,z,sx,sy,sz (1σ, m) from the file's `covariance:`.
    #[arg(long, conflicts_with = "joints")]
    uncertainty: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let cal = super::read_geometry(&args.params, "--params")?;
    let covariance = match &args.uncertainty {
        Some(_) => Some(
            cal.covariance()
                .with_context(|| args.params.display().to_string())?
                .ok_or_else(|| {
                    anyhow::anyhow!(
                        "{}: no `covariance:` (write it with `armcmm calibrate`); --uncertainty needs one",
                        args.params.display()
                    )
                })?,
        ),
        None => None,
    };
    let (reader, name): (Box<dyn BufRead>, String) =
        match args.uncertainty.as_ref().or(args.joints.as_ref()) {
            Some(p) => (
                Box::new(std::io::BufReader::new(
                    std::fs::File::open(p)
                        .with_context(|| format!("{}: cannot open", p.display()))?,
                )),
                p.display().to_string(),
            ),
            None => (Box::new(std::io::stdin().lock()), "<stdin>".to_string()),
        };
    let rows = csv::read_joints(reader, &name)?;
    let stdout = std::io::stdout().lock();
    let mut out = BufWriter::new(stdout);
    if let Some(c) = &covariance {
        writeln!(out, "x,y,z,sx,sy,sz")?;
        for q in &rows {
            let p = model::position(&cal.params, q);
            let s = c.position_sigma(&cal.params, q);
            writeln!(
                out,
                "{:?},{:?},{:?},{:?},{:?},{:?}",
                p.x, p.y, p.z, s.x, s.y, s.z
            )?;
        }
        out.flush()?;
        return Ok(());
    }
    writeln!(out, "x,y,z")?;
    for q in &rows {
        let p = model::position(&cal.params, q);
        writeln!(out, "{:?},{:?},{:?}", p.x, p.y, p.z)?;
    }
    out.flush()?;
    Ok(())
}
