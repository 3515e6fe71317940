//! The ground link's protocol: telecommands and telemetry as CCSDS Space Packets with PUS-C
//! services ([`pus`]), carried in CCSDS transfer frames with COP-1 and SDLS ([`frames`]).

pub mod frames;
pub mod pus;
