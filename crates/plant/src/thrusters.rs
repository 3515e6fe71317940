//! The eight on/off gas jets and their solenoid valves.

use crate::spec::ThrusterSpec;
use fsw::hw::THRUSTER_COUNT;

/// Where a valve is in its open/close cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ValvePhase {
    /// Shut, no flow.
    Shut,
    /// Drive bit seen at `since` (s); opens after the open delay. Still shut.
    Opening {
        /// Plant time the opening began (s).
        since: f64,
    },
    /// Open since `since` (s): gas flows, the jet pushes.
    Open {
        /// Plant time the valve opened (s).
        since: f64,
    },
    /// Closing since `since` (s): still open until the close delay has run.
    Closing {
        /// Plant time the closing began (s).
        since: f64,
    },
}

/// A valve fault.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ValveFault {
    /// Works.
    #[default]
    None,
    /// Open whatever the command.
    StuckOpen,
    /// Shut whatever the command.
    StuckShut,
}

/// One jet: its spec, its valve state and fault.
#[derive(Clone, Debug)]
pub struct Thruster {
    /// The jet's description (base-frame position and force direction, timings).
    pub spec: ThrusterSpec,
    /// Valve phase.
    pub phase: ValvePhase,
    /// Injected fault.
    pub fault: ValveFault,
}

impl Thruster {
    /// Whether gas flows through the nozzle now.
    pub fn flowing(&self) -> bool {
        match self.fault {
            ValveFault::StuckOpen => true,
            ValveFault::StuckShut => false,
            ValveFault::None => {
                matches!(
                    self.phase,
                    ValvePhase::Open { .. } | ValvePhase::Closing { .. }
                )
            }
        }
    }

    /// Advances the valve to plant time `t` (s) under drive bit `cmd`.
    ///
    /// The valve opens `open_delay` after the bit is set; once open it stays open at least
    /// `min_on_time`; it starts closing when the bit is clear and the minimum on-time is served,
    /// and shuts `close_delay` later. A bit that comes back during closing reopens it after
    /// it has shut (the solenoid's armature has to travel back).
    pub fn update(&mut self, t: f64, cmd: bool) {
        // Compare with a small tolerance so that delays land on the step they are due.
        const EPS: f64 = 1e-9;
        let s = &self.spec;
        self.phase = match self.phase {
            ValvePhase::Shut if cmd => {
                if s.open_delay <= EPS {
                    ValvePhase::Open { since: t }
                } else {
                    ValvePhase::Opening { since: t }
                }
            }
            ValvePhase::Shut => ValvePhase::Shut,
            ValvePhase::Opening { since } if t - since + EPS >= s.open_delay => {
                ValvePhase::Open { since: t }
            }
            p @ ValvePhase::Opening { .. } => p,
            ValvePhase::Open { since } if !cmd && t - since + EPS >= s.min_on_time => {
                if s.close_delay <= EPS {
                    ValvePhase::Shut
                } else {
                    ValvePhase::Closing { since: t }
                }
            }
            p @ ValvePhase::Open { .. } => p,
            ValvePhase::Closing { since } if t - since + EPS >= s.close_delay => ValvePhase::Shut,
            p @ ValvePhase::Closing { .. } => p,
        };
    }
}

/// The bank of eight jets.
#[derive(Clone, Debug)]
pub struct ThrusterBank {
    /// The jets, in valve-bit order.
    pub jets: Vec<Thruster>,
}

impl ThrusterBank {
    /// All valves shut, no faults.
    pub fn new(specs: &[ThrusterSpec]) -> Self {
        ThrusterBank {
            jets: specs
                .iter()
                .map(|s| Thruster {
                    spec: s.clone(),
                    phase: ValvePhase::Shut,
                    fault: ValveFault::None,
                })
                .collect(),
        }
    }

    /// Advances every valve to time `t` (s) under the valve bit mask `valves`.
    pub fn update(&mut self, t: f64, valves: u8) {
        for (i, j) in self.jets.iter_mut().enumerate() {
            j.update(t, i < THRUSTER_COUNT && valves & (1 << i) != 0);
        }
    }

    /// Bit mask of the jets with gas flowing.
    pub fn flowing_mask(&self) -> u8 {
        self.jets
            .iter()
            .enumerate()
            .filter(|(_, j)| j.flowing())
            .fold(0, |m, (i, _)| m | (1 << i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jet() -> Thruster {
        Thruster {
            spec: ThrusterSpec {
                position: [0.25, 0.0],
                direction: [0.0, 1.0],
                thrust: 1.0,
                open_delay: 0.008,
                close_delay: 0.006,
                min_on_time: 0.012,
                mass_flow: 1e-3,
                solenoid_power: 6.0,
            },
            phase: ValvePhase::Shut,
            fault: ValveFault::None,
        }
    }

    /// Runs 1 ms steps with a command pulse of `pulse_ms`, returning the milliseconds of flow and
    /// the first step that flowed.
    fn run(pulse_ms: u32) -> (u32, Option<u32>) {
        let mut j = jet();
        let mut on = 0;
        let mut first = None;
        for k in 0..100u32 {
            j.update(f64::from(k) * 1e-3, k < pulse_ms);
            if j.flowing() {
                on += 1;
                first.get_or_insert(k);
            }
        }
        (on, first)
    }

    #[test]
    fn open_delay_min_on_time_and_close_delay() {
        // A 1 ms pulse still yields min on-time plus close delay of flow, 8 ms late.
        assert_eq!(run(1), (12 + 6, Some(8)));
        // A long pulse: flow from the open delay to pulse end + close delay.
        assert_eq!(run(40), (40 - 8 + 6, Some(8)));
    }

    #[test]
    fn faults_override_the_command() {
        let mut j = jet();
        j.fault = ValveFault::StuckOpen;
        j.update(0.0, false);
        assert!(j.flowing());
        j.fault = ValveFault::StuckShut;
        for k in 0..20 {
            j.update(f64::from(k) * 1e-3, true);
        }
        assert!(!j.flowing());
    }
}
