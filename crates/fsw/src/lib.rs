//! Flight software for the free-flying two-armed robot.
//!
//! The flight core is `no_std` and allocates nothing after initialisation. It sees the robot only
//! through the hardware frames of [`hw`], as the target computer saw its ADC/DAC boards, valve
//! drivers and vision link, so the same code runs in lockstep with the simulator and against a wall
//! clock.
#![cfg_attr(not(feature = "std"), no_std)]

pub mod cmd;
pub mod events;
pub mod exec;
pub mod fdir;
pub mod hw;
pub mod modes;
pub mod params;
pub mod sched;
pub mod thrusters;
pub mod time;
pub mod tlm;
