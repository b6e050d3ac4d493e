//! Environments built on symrl: the flagship UAV coverage path planning (feature
//! `uav-cpp`, on by default), and CartPole-v1 and Pendulum-v1 exact to Gymnasium with
//! traces of Gymnasium to replay.

pub mod cartpole;
pub mod gymnasium;
pub mod pendulum;
pub mod replay;
#[cfg(feature = "uav-cpp")]
pub mod uav_cpp;
