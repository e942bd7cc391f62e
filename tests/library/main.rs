//! The library's integration tests: the model (scalar and batch), the calibration file, the calibration engine (against scipy), pairing, the simulator, the live session, the ROS argument and message rules, DDS Security's start rules, the interface package and the fuzz corpus.

#[path = "../support/mod.rs"]
mod support;

mod batch;
mod calfile;
mod calibrate;
mod csv;
mod fuzz_corpus;
mod interfaces;
mod model;
mod pairing;
mod promises;
mod props;
mod scipy;
mod security;
mod session;
mod sim;
mod touch;
