//! The bottom layer: the units, the clock and the hardware frames, all the plant shares with the
//! flight software.
//!
//! - [`time`]: the mission clock ([`time::Instant`], [`time::Duration`]) in integer ticks.
//! - [`num`]: small numeric helpers.
//! - [`hw`]: the frames of the flight computer's boards (ADC/DAC, valve drivers, vision link) and
//!   their wire form.

pub mod hw;
#[allow(
    clippy::indexing_slicing,
    reason = "the fixed-size linear algebra indexes its rows and columns (14 sites)"
)]
pub mod num;
pub mod time;
