//! Recorded sessions: reading and writing rosbag2 MCAP (against the Python readers), damage, offline calibration from bags, the bag subcommands, sessions of several bags and rosbag2 directories.

#[path = "../support/mod.rs"]
mod support;

mod calibration;
mod cli;
mod errors;
mod interop;
mod reader;
mod sessions;
mod writer;
