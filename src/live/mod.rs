//! The live node's logic, without DDS: the node as a sans-io [`session::Session`] (inputs
//! in with the time, outputs back), its ROS parameters and checked configuration
//! ([`config`]), what `ros2 param` says and may change about them ([`descriptors`]) and serves through
//! its parameter services ([`parameters`]), the QoS of its topics and their overrides ([`qos`]), what it starts with ([`startup`]), the
//! health report's accounting ([`diagnostics`]), and the files it keeps: the calibration
//! in use, its history and the gathered points ([`persist`]).

pub mod config;
pub mod descriptors;
pub mod diagnostics;
pub mod parameters;
pub mod persist;
pub mod qos;
pub mod session;
pub mod startup;

pub use session::Session;
