//! The `armcmm` command-line tool: thin subcommands over the `armcmm` library.

mod cli;
#[cfg(feature = "node")]
mod node;

fn main() -> std::process::ExitCode {
    init_logging();
    quiet_guarded_panics();
    match cli::run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("armcmm: error: {}", one_line(&e));
            std::process::ExitCode::from(1)
        }
    }
}

/// The error and its causes on one line, each cause once: a cause whose text is already
/// in the message (an I/O error its wrapper prints) is not repeated.
fn one_line(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if out.contains(&c) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&c);
    }
    out.replace('\n', " ")
}

/// `RUST_LOG` if set; else info for armcmm, warnings for RustDDS and ros2-client (without
/// RustDDS's per-datagram size warnings). The `armcmm` target is let through at every level so `--log-level` can raise
/// it with `log::set_max_level`.
fn init_logging() {
    let mut b = env_logger::Builder::new();
    match std::env::var("RUST_LOG") {
        Ok(spec) => {
            b.parse_filters(&spec);
            b.init();
        }
        Err(_) => {
            b.filter_level(log::LevelFilter::Info)
                .filter_module("armcmm", log::LevelFilter::Trace)
                .filter_module("rustdds", log::LevelFilter::Warn)
                .filter_module("rustdds::network::udp_sender", log::LevelFilter::Error)
                .filter_module("ros2_client", log::LevelFilter::Warn)
                .filter_module("ros2_client::distributions", log::LevelFilter::Error)
                .init();
            log::set_max_level(log::LevelFilter::Info);
        }
    }
}

/// Panics that the bag reader turns into errors (a known mcap-crate bug on malformed
/// records) are logged at debug level instead of printed; every other panic is reported as
/// usual.
fn quiet_guarded_panics() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        if armcmm::bag::inside_mcap_guard() {
            log::debug!("mcap parser panic (reported as an error): {info}");
        } else {
            default(info);
        }
    }));
}
