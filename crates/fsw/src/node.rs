//! The flight computer's end of the link: the messages it exchanges with the plant's side, its
//! configuration, and the loop a flight computer runs ([`Node::serve`]) — the same code in the
//! `fsw-node` process and in the Cortex-M7 firmware. Nothing here allocates.
//!
//! # Messages
//!
//! Every message is `[kind u8][version u8][length u16][body][session u64][counter u32][tag]`,
//! little-endian; the length counts the whole message and the tag, a MAC keyed with the run's
//! key, covers everything before it ([`auth`]). On a datagram socket one message is one
//! datagram; on a byte stream the header's length frames it. A message that fails any check
//! (length, version, tag, session, counter, kind, layout) is dropped and counted: it never ends
//! a run, never moves the clock or a sequence.
//!
//! | kind | from | body |
//! |---|---|---|
//! | `C` config | plant side | [`FlightConfig`]: the flight clock's origin on the mission's time scale and the time reports' rate, robot model, thrusters, calibration, joint limits, parameters, control settings, the known object |
//! | `R` ready | flight side | 0 when the flight software started, else a [`BootError`] code and a parameter id; the run's session |
//! | `T` tick | plant side | flags (bit 0: a sensor frame follows), telecommand count, downlink grant (the telemetry packets the radio takes in this tick), the plant time of this base tick (ns), the sensor frame (wire form), the telecommands as received (each a u16 length, then its bytes) |
//! | `Y` reply | flight side | flags (bit 0: an actuator frame follows), telemetry packet count, the actuator frame (wire form), the [`TickReport`] (the tick and the groups due in it), the telemetry packets the downlink gave, at most the grant (each a u16 length, then its bytes) |
//! | `Q` stop | plant side | — |
//! | `D` done | flight side | ticks run, the flight side's own digest of the frames, sensor frames refused and lost, the [`Meter`]'s figures, messages dropped |
//!
//! The plant side owns time: the flight clock is set to each tick message's stamp. A tick
//! without a sensor frame (the plant's frame was lost on the way) still advances the clock, so
//! the flight software sees its sensor frame grow stale, as it would on its own oscillator.
//! A stamp is taken only if it follows the last one by at most [`MAX_STAMP_STEP`] per message
//! counted since, and a sensor frame's number only if it follows the last one by at most the
//! ticks since: never a jump.
//!
//! # Layout
//!
//! - `config`: the boot configuration a config message carries, and [`boot`];
//! - `message`: every other message's layout, encoder and decoder, and the checks before a tag;
//! - [`auth`]: the tag, the session and the counter;
//! - `serve`: the [`Node`], its [`Node::step`] over one message and its loop over a [`Transport`];
//! - [`spacelink`]: the robot's end of the space link, for ticks that carry frames.

pub mod auth;
mod config;
#[cfg(test)]
mod hostile;
mod message;
mod serve;
pub mod spacelink;

pub use auth::{KEY_LEN, KeyError, LinkKey, TRAILER_LEN, Trailer};
pub use config::*;
pub use message::*;
pub use serve::*;

use crate::base::hw::{ACTUATOR_WIRE_LEN, SENSOR_WIRE_LEN};
use crate::protocol::frames::{tc::FRAME_MAX as TC_FRAME_MAX, tm::TM_FRAME_LEN};
use crate::protocol::pus::{TM_MAX_LEN, UPLINK_MAX_LEN};

/// Version of the message layouts.
pub const LINK_VERSION: u8 = 6;
/// Kind byte of a config message.
pub const MSG_CONFIG: u8 = b'C';
/// Kind byte of a ready message.
pub const MSG_READY: u8 = b'R';
/// Kind byte of a tick message.
pub const MSG_TICK: u8 = b'T';
/// Kind byte of a reply message.
pub const MSG_REPLY: u8 = b'Y';
/// Kind byte of a stop message.
pub const MSG_STOP: u8 = b'Q';
/// Kind byte of a done message.
pub const MSG_DONE: u8 = b'D';
/// Header bytes before a message's body.
pub const HEADER_LEN: usize = 4;
/// The longest message (bytes): a tick with every telecommand, a reply with every granted
/// telemetry packet.
pub const MAX_MESSAGE: usize = 2048;
/// The most plant time one tick message may move the flight clock past the last one, per
/// message counted since (ns): a stamp further ahead is a jump, and refused.
pub const MAX_STAMP_STEP: u64 = 1_000_000_000;
/// Telecommands one tick message may carry.
pub const MAX_UPLINK: usize = crate::exec::UPLINK_QUEUE;
/// Telemetry packets one reply may carry: the most a tick's grant may ask for.
pub const MAX_DOWNLINK: usize = 4;
/// Length of a [`TickReport`] on the wire (bytes).
pub const REPORT_LEN: usize = 12;

const _: () = assert!(
    HEADER_LEN + 4 + ACTUATOR_WIRE_LEN + REPORT_LEN + MAX_DOWNLINK * (2 + TM_MAX_LEN) + TRAILER_LEN
        <= MAX_MESSAGE
);
const _: () = assert!(
    HEADER_LEN + 12 + SENSOR_WIRE_LEN + MAX_UPLINK * (2 + TC_FRAME_MAX) + TRAILER_LEN
        <= MAX_MESSAGE
);
const _: () = assert!(TC_FRAME_MAX >= UPLINK_MAX_LEN && TM_FRAME_LEN >= TM_MAX_LEN);
const _: () = assert!(
    HEADER_LEN
        + 4
        + ACTUATOR_WIRE_LEN
        + REPORT_LEN
        + MAX_DOWNLINK * (2 + TM_FRAME_LEN)
        + TRAILER_LEN
        <= MAX_MESSAGE
);
/// Tick flag: a sensor frame follows.
const TICK_SENSORS: u8 = 1;
/// Tick and reply flag: the uplink holds TC transfer frames and the downlink TM transfer
/// frames ([`spacelink`]), not bare packets.
pub const FLAG_FRAMES: u8 = 2;

#[cfg(test)]
mod tests;
