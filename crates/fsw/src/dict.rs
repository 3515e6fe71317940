//! Ids, capacities, dictionaries and failure codes: one table each, importing no component.
//!
//! - [`cmd`]: the telecommands with their argument codec and the failure codes of a refusal.
//! - [`events`]: throttled events with typed arguments.
//! - [`tlm`]: the telemetry points.
//! - [`params`]: the bounded parameters.

pub mod cmd;
pub mod events;
pub mod params;
pub mod tlm;
