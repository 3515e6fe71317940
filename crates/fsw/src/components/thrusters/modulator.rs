//! The sigma-delta modulation of the allocation over a control cycle's valve slots, with the
//! minimum on-time.

use super::*;
use crate::base::num::clamp;

/// Most valve slots one control cycle may hold.
pub const MAX_SLOTS: usize = 16;

/// Why a modulator configuration was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModulatorError {
    /// Slot count zero or above [`MAX_SLOTS`].
    BadSlotCount,
    /// Minimum on-time of zero slots.
    ZeroMinOn,
}

impl core::fmt::Display for ModulatorError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ModulatorError::BadSlotCount => {
                write!(f, "the slot count is zero or above {MAX_SLOTS}")
            }
            ModulatorError::ZeroMinOn => write!(f, "the minimum on-time is zero slots"),
        }
    }
}

impl core::error::Error for ModulatorError {}

/// The valve patterns of one control cycle, one per slot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ValveSchedule<const S: usize> {
    /// Pattern for each slot, in time order.
    pub slots: [u8; S],
}

impl<const S: usize> ValveSchedule<S> {
    /// All valves shut for the cycle.
    pub const SHUT: Self = Self { slots: [0; S] };

    /// The pattern of slot `s` (shut outside the cycle).
    pub fn slot(&self, s: usize) -> u8 {
        self.slots.get(s).copied().unwrap_or(0)
    }

    /// Valve-slots open over the cycle (gas use in units of one jet for one slot).
    pub fn valve_slots(&self) -> u32 {
        self.slots.iter().map(|p| p.count_ones()).sum()
    }

    /// The mean wrench over the cycle: what the controller should take as the thrusters'
    /// contribution this cycle (momentum targets, expected acceleration).
    pub fn mean_wrench(&self, table: &PatternTable) -> Wrench {
        let mut w = Wrench::ZERO;
        for p in self.slots {
            w += table.wrench(p);
        }
        w * (1.0 / S as f64)
    }
}

/// Sigma-delta modulator over `S` slots per cycle, with minimum on-time.
#[derive(Clone, Copy, Debug)]
pub struct Modulator<const S: usize> {
    min_on: u8,
    /// Flow time minus command time of a pulse (slots): close delay − open delay.
    delta: i8,
    /// Consecutive slots each valve has been open (0 = shut).
    on_run: [u8; THRUSTER_COUNT],
    /// Accumulated shortfall (wrench × slots).
    err: Wrench,
    /// Carry the shortfall across cycles (true), or restart each cycle from zero.
    carry: bool,
}

impl<const S: usize> Modulator<S> {
    /// A modulator whose valves stay open at least `min_on_slots` slots once opened.
    pub fn new(min_on_slots: u8, carry: bool) -> Result<Self, ModulatorError> {
        if S == 0 || S > MAX_SLOTS {
            return Err(ModulatorError::BadSlotCount);
        }
        if min_on_slots == 0 {
            return Err(ModulatorError::ZeroMinOn);
        }
        Ok(Self {
            min_on: min_on_slots,
            delta: 0,
            on_run: [0; THRUSTER_COUNT],
            err: Wrench::ZERO,
            carry,
        })
    }

    /// A modulator for real valves with timing `t` (slots): pulses are commanded at least
    /// [`ValveTiming::command_min_on`] slots so that the flow time is linear in the command time,
    /// `flow = command + δ`, and every rising edge books the pulse's offset δ.
    pub fn for_valves(t: &ValveTiming, carry: bool) -> Result<Self, ModulatorError> {
        let mut m = Self::new(t.command_min_on(), carry)?;
        m.delta = t.pulse_offset();
        Ok(m)
    }

    /// Commanded minimum pulse (slots).
    pub fn min_on(&self) -> u8 {
        self.min_on
    }

    /// The accumulated shortfall (wrench × slots).
    pub fn shortfall(&self) -> Wrench {
        self.err
    }

    /// Records that the valves were shut regardless (Safe, valves disabled): forgets the
    /// shortfall and the valves' on-times.
    pub fn force_shut(&mut self) {
        self.on_run = [0; THRUSTER_COUNT];
        self.err = Wrench::ZERO;
    }

    /// Valves that must stay open in the next slot (opened less than `min_on` slots ago).
    pub fn must_stay_on(&self) -> u8 {
        let mut m = 0u8;
        for (i, r) in self.on_run.iter().enumerate() {
            if *r > 0 && *r < self.min_on {
                m |= 1 << i;
            }
        }
        m
    }

    /// Valves open in the last slot planned.
    pub fn open(&self) -> u8 {
        let mut m = 0u8;
        for (i, r) in self.on_run.iter().enumerate() {
            if *r > 0 {
                m |= 1 << i;
            }
        }
        m
    }

    /// Plans one cycle's slots for `demand` (N, N, N·m, base frame). A non-finite demand is
    /// treated as zero.
    pub fn plan(&mut self, table: &PatternTable, demand: Wrench) -> ValveSchedule<S> {
        let demand = if demand.is_finite() {
            demand
        } else {
            Wrench::ZERO
        };
        if !self.carry {
            self.err = Wrench::ZERO;
        }
        let h = self.min_on;
        let reach = table.reach() * f64::from(h);
        let mut out = ValveSchedule::SHUT;
        for slot in out.slots.iter_mut() {
            let open = self.open();
            let p = table
                .best_committed(demand, self.err, self.must_stay_on(), open, h, self.delta)
                .pattern;
            *slot = p;
            // A pulse flows δ slots longer (or shorter) than commanded: book it at its rising edge.
            let rising = p & !open;
            let e =
                self.err + demand - table.wrench(p) - table.wrench(rising) * f64::from(self.delta);
            self.err = Wrench::new(
                clamp(e.fx, -reach.fx, reach.fx),
                clamp(e.fy, -reach.fy, reach.fy),
                clamp(e.tz, -reach.tz, reach.tz),
            );
            for (i, r) in self.on_run.iter_mut().enumerate() {
                *r = if p & (1 << i) != 0 {
                    r.saturating_add(1)
                } else {
                    0
                };
            }
        }
        out
    }
}
