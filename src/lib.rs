//! armcmm: calibration and coordinates for articulated-arm coordinate measuring machines.
//!
//! The library holds the pair-unit arm model ([`model`]), its parameters ([`params`]), the
//! calibration file ([`calfile`]) and CSV input ([`csv`]). It has no DDS in it: the ROS 2
//! node and the command-line tool in the `armcmm` binary are thin layers over it.
//! Units are SI throughout: metres and radians.

pub mod bag;
pub mod calfile;
pub mod calib;
pub mod cdr_fast;
pub mod csv;
pub mod diagnostics;
pub mod error;
pub mod ingest;
pub mod livecal;
pub mod model;
pub mod msgs;
pub mod nodeconfig;
pub mod pairing;
pub mod params;
pub mod replay;
pub mod rosargs;
pub mod sim;
pub mod srv;

pub use calfile::CalibrationFile;
pub use csv::ControlPoint;
pub use error::{Error, Result};
pub use params::{Joints, Params, JOINT_NAMES, N_JOINTS, N_PARAMS, PARAM_NAMES};
