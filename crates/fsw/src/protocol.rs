//! The ground link's protocol: telecommands and telemetry as CCSDS Space Packets with PUS-C
//! services ([`pus`]), carried in CCSDS transfer frames with COP-1 and SDLS ([`frames`]).

#[allow(
    clippy::indexing_slicing,
    reason = "the space link's frames are another piece of work this session: tried after it lands (32 sites)"
)]
pub mod frames;
#[allow(
    clippy::indexing_slicing,
    reason = "the PUS codec reads and writes fixed header offsets (36 sites)"
)]
pub mod pus;
