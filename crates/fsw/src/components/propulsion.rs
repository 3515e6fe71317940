//! Propulsion: the base's eight jets as one component of the fast rate group.
//!
//! In: the base wrench demand of the base law (N, N, N·m, base frame) or none when the mode
//! allows no thrust; the estimate's unmodelled wrench for the jet-health fit; FDIR's derating of
//! a weak jet. Out: the planned mean wrench of the fast cycle ([`Propulsion::plan`]) and the
//! valve bits of each base tick ([`Propulsion::valve_bits`]); its housekeeping points, the
//! valve bits and the gas used ([`Propulsion::housekeeping`]).
//!
//! It owns the allocation (the pattern table of [`crate::components::thrusters`] on the layout
//! in use), the sigma-delta modulation and minimum on-time ([`Modulator`]), the valves' timing
//! ([`ValveModel`]), each jet's health and derating ([`JetHealth`]) and the gas accounting
//! (valve-slots flowing).

use crate::base::hw::THRUSTER_COUNT;
use crate::components::jets::{JetHealth, JetSuspect};
use crate::components::sched::{ROBOT_BASE_HZ, ROBOT_GROUPS};
use crate::components::thrusters::{
    AllocWeights, Modulator, ModulatorError, PatternTable, ThrusterGeometry, ValveModel,
    ValveSchedule, ValveTiming, Wrench,
};
use crate::dict::params::{ParamId, Params};
use crate::dict::tlm::{Point, Telemetry};

/// Valve slots per fast cycle: one per base tick.
pub const SLOTS: usize = ROBOT_GROUPS[0].divisor as usize;

/// The valve timing the parameters describe, in base ticks.
pub fn valve_timing(p: &Params) -> ValveTiming {
    ValveTiming::from_secs(
        p.get(ParamId::ValveOpenDelay),
        p.get(ParamId::ValveCloseDelay),
        p.get(ParamId::ValveMinOn),
        1.0 / f64::from(ROBOT_BASE_HZ),
    )
}

/// The allocation cost's weights the parameters set.
pub fn weights(p: &Params) -> AllocWeights {
    AllocWeights {
        force: p.get(ParamId::AllocForceWeight),
        torque: p.get(ParamId::AllocTorqueWeight),
        gas: p.get(ParamId::AllocGasWeight),
    }
}

/// The jets, their valves and their gas.
#[derive(Clone, Debug)]
pub struct Propulsion {
    /// The layout as built.
    rated: ThrusterGeometry,
    /// The layout the allocation counts on: the rated one, less any jet FDIR judged weak.
    geometry: ThrusterGeometry,
    table: PatternTable,
    jets: JetHealth,
    /// Share of the current fast cycle each jet is predicted to flow (1).
    flow: [f64; THRUSTER_COUNT],
    modulator: Modulator<SLOTS>,
    valves: ValveModel,
    schedule: ValveSchedule<SLOTS>,
    /// The base tick the current schedule's first slot is.
    schedule_tick: u64,
    /// Valve-slots flowing since start.
    valve_slots: u64,
    /// The valve bits last written.
    valves_out: u8,
}

impl Propulsion {
    /// On `geometry`, with the weights and the valve timing of `params`; valves shut.
    pub fn new(geometry: ThrusterGeometry, params: &Params) -> Result<Self, ModulatorError> {
        let timing = valve_timing(params);
        let modulator = Modulator::for_valves(&timing, true)?;
        Ok(Self {
            rated: geometry,
            geometry,
            table: PatternTable::new(&geometry, weights(params)),
            jets: JetHealth::new(&geometry),
            flow: [0.0; THRUSTER_COUNT],
            modulator,
            valves: ValveModel::new(timing),
            schedule: ValveSchedule::SHUT,
            schedule_tick: 0,
            valve_slots: 0,
            valves_out: 0,
        })
    }

    /// Rebuilds what parameter `id` feeds: the pattern table for the allocation weights, the
    /// modulator and valve model for the valve timing (a timing the modulator cannot honour is
    /// not taken). Allocates nothing.
    pub fn param_changed(&mut self, id: ParamId, params: &Params) {
        match id {
            ParamId::AllocForceWeight | ParamId::AllocTorqueWeight | ParamId::AllocGasWeight => {
                self.table = PatternTable::new(&self.geometry, weights(params));
            }
            ParamId::ValveMinOn | ParamId::ValveOpenDelay | ParamId::ValveCloseDelay => {
                let t = valve_timing(params);
                if t != *self.valves.timing()
                    && let Ok(m) = Modulator::for_valves(&t, true)
                {
                    self.modulator = m;
                    self.valves.set_timing(t);
                }
            }
            _ => {}
        }
    }

    /// A jet FDIR judged weak: the allocation counts it at `efficiency` (1) from the next fast
    /// cycle (a layout that would no longer make every wrench is not taken: the thruster-anomaly
    /// monitor answers that one), and the jet-health fit starts over on the new layout.
    pub fn derate(&mut self, jet: usize, efficiency: f64, params: &Params) {
        if let Some(g) = self.geometry.derated(jet, efficiency) {
            self.geometry = g;
            self.table = PatternTable::new(&self.geometry, weights(params));
            self.jets.derated(jet, efficiency);
        }
    }

    /// Faults cleared: the rated layout again, and the jet-health fit from scratch.
    pub fn restore(&mut self, params: &Params) {
        self.geometry = self.rated;
        self.table = PatternTable::new(&self.geometry, weights(params));
        self.jets.restart();
    }

    /// The jet-health fit's step on the cycle just gone: the base's heading `theta` (rad) and
    /// the estimate's unmodelled wrench `[F_x, F_y, τ]` (N, N, N·m, table frame) over `dt` (s).
    pub fn observe(&mut self, theta: f64, unmodelled: [f64; 3], dt: f64) {
        self.jets
            .step(&self.geometry, &self.flow, theta, unmodelled, dt);
    }

    /// Plans the fast cycle starting at base tick `tick` for `demand` (none: valves shut, the
    /// modulator's memory cleared), and returns the mean wrench the valves are predicted to
    /// make over it (base frame), delays and minimum on-time included.
    pub fn plan(&mut self, tick: u64, demand: Option<Wrench>) -> Wrench {
        match demand {
            Some(d) => self.schedule = self.modulator.plan(&self.table, d),
            None => {
                self.modulator.force_shut();
                self.schedule = ValveSchedule::SHUT;
            }
        }
        self.schedule_tick = tick;
        let flowing = self.valves.predict(&self.schedule);
        let thrust = flowing.mean_wrench(&self.table);
        self.flow = core::array::from_fn(|i| {
            (0..SLOTS)
                .filter(|&k| flowing.slot(k) & (1 << i) != 0)
                .count() as f64
                / SLOTS as f64
        });
        thrust
    }

    /// The valve bits to write at base tick `tick` (shut when `allowed` is false, and past the
    /// cycle's last slot), with the valve model and the gas count stepped.
    pub fn valve_bits(&mut self, tick: u64, allowed: bool) -> u8 {
        let slot = tick.saturating_sub(self.schedule_tick);
        // A slot past the cycle's last reads shut (`slot` is bounded; the conversion keeps a
        // 32-bit target from wrapping a late tick into the cycle).
        let valves = match usize::try_from(slot) {
            Ok(s) if allowed => self.schedule.slot(s),
            _ => 0,
        };
        let flowing = self.valves.step(valves);
        self.valve_slots += u64::from(flowing.count_ones());
        self.valves_out = valves;
        valves
    }

    /// Writes its housekeeping points, once a base tick after the valve bits: the bits written
    /// and the gas spent.
    pub fn housekeeping(&self, tlm: &mut Telemetry) {
        tlm.set(Point::Valves, f64::from(self.valves_out));
        tlm.set(Point::GasUsed, self.gas_used());
    }

    /// The valve schedule of the current fast cycle.
    pub fn schedule(&self) -> &ValveSchedule<SLOTS> {
        &self.schedule
    }

    /// Valve-seconds of gas spent since start (s), as the valve model predicts them flowing.
    pub fn gas_used(&self) -> f64 {
        self.valve_slots as f64 / f64::from(ROBOT_BASE_HZ)
    }

    /// The valve model (white box, for the executive's tests).
    #[cfg(test)]
    pub(crate) fn valves(&self) -> &ValveModel {
        &self.valves
    }

    /// Each jet's predicted share of the current cycle (white box, for the executive's tests).
    #[cfg(test)]
    pub(crate) fn flow(&self) -> [f64; THRUSTER_COUNT] {
        self.flow
    }

    /// The base tick of the current schedule's first slot (white box, for the executive's
    /// tests).
    #[cfg(test)]
    pub(crate) fn schedule_tick(&self) -> u64 {
        self.schedule_tick
    }

    /// The modulator (white box, for the executive's tests).
    #[cfg(test)]
    pub(crate) fn modulator(&self) -> &Modulator<SLOTS> {
        &self.modulator
    }

    /// The pattern table in use (white box, for the executive's tests).
    #[cfg(test)]
    pub(crate) fn table(&self) -> &PatternTable {
        &self.table
    }

    /// The jet the health fit suspects, if any.
    pub fn jet_suspect(&self) -> Option<JetSuspect> {
        self.jets.suspect()
    }
}

#[cfg(test)]
mod tests;
