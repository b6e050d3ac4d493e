//! Environments built on symrl.

pub mod uav_cpp;
