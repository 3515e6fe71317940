//! MCAP logging of freeflyer telemetry and ground truth in Foxglove's well-known schemas.
