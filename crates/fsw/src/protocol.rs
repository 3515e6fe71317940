//! The ground link's protocol: telecommands and telemetry as CCSDS Space Packets with PUS-C
//! services.

pub mod pus;
