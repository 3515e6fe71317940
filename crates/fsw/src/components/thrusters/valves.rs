//! The solenoid valves' timing and the model that predicts what they flow.

use super::*;

/// Solenoid valve timing, in slots (base ticks), as the valve behaves: it opens `open_delay`
/// after its drive bit is set, stays open at least `min_on` once open, starts closing when the bit
/// is clear and the minimum is served, and shuts `close_delay` later (gas flows while closing).
///
/// A commanded pulse of `L` slots therefore flows `max(L − open_delay, min_on) + close_delay`
/// slots: linear, `L + δ` with `δ = close_delay − open_delay`, once `L ≥ min_on + open_delay`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ValveTiming {
    /// Drive bit set to gas flowing (slots).
    pub open_delay: u8,
    /// Drive bit cleared (after the minimum on-time) to gas stopped (slots).
    pub close_delay: u8,
    /// Least time open once open (slots).
    pub min_on: u8,
}

impl ValveTiming {
    /// Ideal valves: no delays, minimum on-time `min_on` slots.
    pub const fn ideal(min_on: u8) -> Self {
        Self {
            open_delay: 0,
            close_delay: 0,
            min_on,
        }
    }

    /// From times in seconds and the slot length `slot` (s), each rounded to the nearest slot
    /// (minimum on-time at least 1, all at most 100).
    pub fn from_secs(open_delay: f64, close_delay: f64, min_on: f64, slot: f64) -> Self {
        let q = |t: f64, lo: f64| {
            let n = libm::round(t / slot);
            if n.is_nan() || n < lo {
                lo as u8
            } else if n > 100.0 {
                100
            } else {
                n as u8
            }
        };
        Self {
            open_delay: q(open_delay, 0.0),
            close_delay: q(close_delay, 0.0),
            min_on: q(min_on, 1.0),
        }
    }

    /// Shortest commanded pulse whose flow time is linear in its length: `min_on + open_delay`.
    pub fn command_min_on(&self) -> u8 {
        self.min_on.saturating_add(self.open_delay).max(1)
    }

    /// Flow time minus command time for such pulses: `close_delay − open_delay` (slots).
    pub fn pulse_offset(&self) -> i8 {
        (i16::from(self.close_delay) - i16::from(self.open_delay)).clamp(-127, 127) as i8
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Shut,
    Opening(u8),
    Open(u8),
    Closing(u8),
}

/// A model of the eight valves at slot resolution, stepped with the drive bits of each slot:
/// predicts which jets are flowing, for the thrust the controller and FDIR should expect.
#[derive(Clone, Copy, Debug)]
pub struct ValveModel {
    timing: ValveTiming,
    phase: [Phase; THRUSTER_COUNT],
}

impl ValveModel {
    /// All valves shut.
    pub const fn new(timing: ValveTiming) -> Self {
        Self {
            timing,
            phase: [Phase::Shut; THRUSTER_COUNT],
        }
    }

    /// The timing modelled.
    pub fn timing(&self) -> &ValveTiming {
        &self.timing
    }

    /// Changes the timing, keeping each valve's phase.
    pub fn set_timing(&mut self, timing: ValveTiming) {
        self.timing = timing;
    }

    /// Applies one slot's drive bits; returns the jets flowing during that slot.
    pub fn step(&mut self, drive: u8) -> u8 {
        let t = self.timing;
        let mut flowing = 0u8;
        for (i, ph) in self.phase.iter_mut().enumerate() {
            let cmd = drive & (1 << i) != 0;
            *ph = match *ph {
                Phase::Shut if cmd && t.open_delay == 0 => Phase::Open(0),
                Phase::Shut if cmd => Phase::Opening(0),
                Phase::Shut => Phase::Shut,
                Phase::Opening(n) if n + 1 >= t.open_delay => Phase::Open(0),
                Phase::Opening(n) => Phase::Opening(n + 1),
                Phase::Open(n) if !cmd && n.saturating_add(1) >= t.min_on => {
                    if t.close_delay == 0 {
                        Phase::Shut
                    } else {
                        Phase::Closing(0)
                    }
                }
                Phase::Open(n) => Phase::Open(n.saturating_add(1)),
                Phase::Closing(n) if n + 1 >= t.close_delay => Phase::Shut,
                Phase::Closing(n) => Phase::Closing(n + 1),
            };
            if matches!(*ph, Phase::Open(_) | Phase::Closing(_)) {
                flowing |= 1 << i;
            }
        }
        flowing
    }

    /// What [`ValveModel::step`] would return over `slots`, without changing the model.
    pub fn predict<const S: usize>(&self, slots: &ValveSchedule<S>) -> ValveSchedule<S> {
        let mut m = *self;
        let mut out = ValveSchedule::SHUT;
        for (o, d) in out.slots.iter_mut().zip(slots.slots) {
            *o = m.step(d);
        }
        out
    }

    /// Forgets everything: all shut (after power to the valves was cut).
    pub fn reset(&mut self) {
        self.phase = [Phase::Shut; THRUSTER_COUNT];
    }
}
