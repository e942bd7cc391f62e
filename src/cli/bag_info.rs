//! `armcmm bag-info`: topics, types, counts and time span of a bag.

use armcmm::bag::BagReader;
use std::path::PathBuf;

#[derive(clap::Args)]
pub struct Args {
    /// The recording: MCAP files or rosbag2 directories, read in order as one session.
    #[arg(required = true)]
    bag: Vec<PathBuf>,
}

fn secs(ns: u64) -> f64 {
    ns as f64 * 1e-9
}

/// `sec.nanosec` exactly.
fn stamp(ns: u64) -> String {
    format!("{}.{:09} s", ns / 1_000_000_000, ns % 1_000_000_000)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let bag = BagReader::open_all(&args.bag)?;
    let (channels, report) = bag.channels()?;
    let names: Vec<String> = args.bag.iter().map(|b| b.display().to_string()).collect();
    println!("file:      {} ({} bytes)", names.join(" + "), bag.len());
    println!("profile:   {}", bag.profile());
    let total: u64 = channels.iter().map(|c| c.messages).sum();
    let start = channels.iter().map(|c| c.first_log_ns).min();
    let end = channels.iter().map(|c| c.last_log_ns).max();
    println!("messages:  {total}");
    if let (Some(a), Some(b)) = (start, end) {
        println!(
            "time span: {} .. {} ({:.3} s, log time)",
            stamp(a),
            stamp(b),
            secs(b - a)
        );
    }
    println!("topics:");
    for c in &channels {
        let (n, a, b) = (c.messages, c.first_log_ns, c.last_log_ns);
        let rate = if b > a && n > 1 {
            (n - 1) as f64 / secs(b - a)
        } else {
            0.0
        };
        println!(
            "  {:<24} {:<34} {:>9} msgs  {:>9.1} Hz  [{} / {}]",
            c.channel.topic,
            c.channel.schema_name,
            n,
            rate,
            c.channel.message_encoding,
            c.channel.schema_encoding
        );
    }
    if report.damage.is_empty() {
        println!("damage:    none");
    } else {
        println!("damage:");
        for d in &report.damage {
            println!("  {d}");
        }
    }
    Ok(())
}
