//! Ids, capacities, dictionaries and failure codes: one table each, importing no component.
//!
//! - [`cmd`]: the telecommands with their argument codec and the failure codes of a refusal.
//! - [`events`]: throttled events with typed arguments.
//! - [`tlm`]: the telemetry points; [`hk`]: the housekeeping structures of them.
//! - [`capacity`]: the queue sizes more than one layer shares.
//! - [`params`]: the bounded parameters.
//! - [`mode`], [`monitor`]: the operating modes' and the FDIR monitors' ids.

pub mod capacity;
pub mod cmd;
#[allow(
    clippy::indexing_slicing,
    reason = "the event dictionary packs and unpacks its arguments by offset (21 sites)"
)]
pub mod events;
pub mod hk;
pub mod mode;
pub mod monitor;
pub mod params;
pub mod tlm;
