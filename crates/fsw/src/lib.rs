//! Flight software for the free-flying two-armed robot.
//!
//! The flight core is `no_std` and allocates nothing after initialisation. It sees the robot only
//! through the hardware frames of [`hw`], as the target computer saw its ADC/DAC boards, valve
//! drivers and vision link, so the same code runs in lockstep with the simulator and against a wall
//! clock.
//!
//! - [`sched`]: rate groups on a 1 kHz base tick at absolute integer deadlines; execution time,
//!   overruns and cycle slips.
//! - [`modes`]: the mode state machine with guarded commanded and automatic transitions.
//! - [`cmd`], [`events`], [`tlm`], [`params`]: the dictionaries (one table each) of commands with
//!   their argument codec, throttled events with typed arguments, telemetry points, bounded
//!   parameters; [`pus`]: the ground link, telecommands and telemetry as CCSDS Space Packets
//!   with PUS-C services (verification, housekeeping, events, functions, scheduling, test,
//!   parameters),
//!   the on-board downlink queue and the telecommand sequence check; [`timetag`]: the
//!   time-based schedule of telecommands uplinked ahead (PUS 11).
//! - [`thrusters`]: 256-pattern allocation with sigma-delta modulation and minimum on-time, and
//!   the pseudo-inverse + PWM baseline it is compared with.
//! - [`fdir`]: persistence-counter monitors with events and responses; [`jets`]: each jet's
//!   efficiency from the base's acceleration residual.
//! - [`exec`]: the executive wiring all of it; the estimator and controller plug in through
//!   [`exec::Controller`].
//! - [`node`]: the flight computer's end of a link to the plant: its messages, its
//!   configuration and the loop a flight computer process or board runs.
//! - [`control`]: the momentum-based estimator and the computed-torque controller of the ARL
//!   robot (augmented Jacobian, O(n) recursion).
#![cfg_attr(not(feature = "std"), no_std)]
// Flight code has no panic of its own making (tests may): a failure is an `Option`, a
// `Result` or a safe mode. What the optimiser cannot prove in bounds is counted on the firmware
// (`.ci/panic-paths`). Indexing and slicing are denied too, but in the modules that allow
// them, each saying why.
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::todo,
        clippy::unimplemented,
        clippy::unreachable,
        clippy::indexing_slicing
    )
)]

pub mod base;
pub mod components;
pub mod dict;
#[allow(
    clippy::indexing_slicing,
    reason = "the fast cycle's joint loops index the joint arrays (8 sites); rewritten only with the M7 counts measured"
)]
pub mod exec;
pub mod node;
pub mod protocol;

// The public paths the host and the plant use, one name each as before the layers.
pub use base::{hw, num, time};
pub use components::{
    controller, estimator, fdir, grippers, guidance, jets, modes, noise, propulsion, sched,
    segment, thrusters, timetag, tracker,
};
pub use dict::{cmd, events, params, tlm};
pub use exec::gnc;
pub use protocol::pus;
