//! The flight software's ports to the outside: how it is built, what the flight computer's
//! loop and the link read and write, and the white-box views the tests and the host use.

use super::*;
use crate::dict::hk::{LAB_LINK_SID, SPACE_LINK_SID};
use crate::dict::tlm::{LAB_LINK_POINTS, SPACE_LINK_POINTS};

/// What the flight software is built from.
#[derive(Clone, Copy, Debug)]
pub struct FswConfig {
    /// Instant of base tick 0.
    pub epoch: Instant,
    /// Where the flight clock sits on the mission's time scale: the on-board time the packets
    /// carry is the flight clock plus this.
    pub origin: TimeOrigin,
    /// Time reports (PUS 9,2): one every 2ⁿ slow cycles, or none ([`TIME_REPORTS_OFF`]) until
    /// a `time_report_rate` command.
    pub time_reports: u8,
    /// Thruster layout.
    pub geometry: ThrusterGeometry,
    /// Counts ↔ units.
    pub calibration: Calibration,
    /// FDIR settings.
    pub fdir: FdirConfig,
}

/// Why the flight software could not start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InitError {
    /// The schedule is invalid.
    Schedule(ScheduleError),
    /// The modulator settings are invalid.
    Modulator(ModulatorError),
}

impl core::fmt::Display for InitError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            InitError::Schedule(e) => write!(f, "the rate-group schedule is invalid: {e}"),
            InitError::Modulator(e) => write!(f, "the valve modulator settings are invalid: {e}"),
        }
    }
}

impl core::error::Error for InitError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            InitError::Schedule(e) => Some(e),
            InitError::Modulator(e) => Some(e),
        }
    }
}
impl<G: Gnc> FlightSoftware<G> {
    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.modes.mode()
    }

    /// The scheduler (timing statistics, next release).
    pub fn scheduler(&self) -> &Scheduler<4> {
        &self.sched
    }

    /// When the next base tick is due: what a lockstep driver sets its clock to, and what a
    /// wall-clock runner sleeps until.
    pub fn next_release_time(&self) -> Instant {
        self.sched.next_release_time()
    }

    /// Live parameters.
    pub fn params(&self) -> &Params {
        &self.io.params
    }

    /// The event queue: what this tick raised until it ends, when it goes to the downlink.
    pub fn events(&self) -> &EventLog<EVENT_QUEUE> {
        &self.events
    }

    /// The telemetry points as last sampled.
    pub fn telemetry(&self) -> &Telemetry {
        &self.tlm
    }

    /// Which housekeeping structures are generated, and how often.
    pub fn housekeeping(&self) -> &Housekeeping {
        self.hk.schedule()
    }

    /// The time-based schedule (PUS 11).
    pub fn time_schedule(&self) -> &TimeSchedule {
        self.dispatch.time_schedule()
    }

    /// The GNC.
    pub fn gnc(&self) -> &G {
        &self.gnc
    }

    /// The GNC, mutably (for a test or the simulator to steer a stand-in).
    pub fn gnc_mut(&mut self) -> &mut G {
        &mut self.gnc
    }

    /// The latest FDIR verdict.
    pub fn fdir_verdict(&self) -> &Verdict {
        self.fdir.verdict()
    }

    /// Arms disabled for a dead motor (bit per arm: joints 0, 1 are arm 0's).
    pub fn disabled_arms(&self) -> u8 {
        self.fdir.disabled_arms()
    }

    /// The valve schedule of the current fast cycle.
    pub fn valve_schedule(&self) -> &ValveSchedule<SLOTS> {
        self.propulsion.schedule()
    }

    /// Mean base wrench the valves are predicted to make over the current fast cycle (base
    /// frame), valve delays and minimum on-time included.
    pub fn thrust(&self) -> Wrench {
        self.io.thrust
    }

    /// Valve-seconds of gas spent since start (s), as the valve model predicts them flowing.
    pub fn gas_used(&self) -> f64 {
        self.propulsion.gas_used()
    }

    /// Sets a parameter as the ground command does (bounds checked), and rebuilds what depends
    /// on it: the pattern table for the allocation weights, the modulator and valve model for the
    /// valve timing. For the binary to load its configuration before the first tick; it allocates
    /// nothing.
    pub fn set_param(&mut self, id: ParamId, value: f64) -> Result<(), ParamError> {
        self.io.params.set(id, value)?;
        self.propulsion.param_changed(id, &self.io.params);
        Ok(())
    }

    /// Takes the next telemetry packet for the link into `out` (at least
    /// [`crate::protocol::pus::TM_MAX_LEN`] bytes): verification and events before housekeeping. Its
    /// length, or `None` when nothing waits.
    pub fn downlink(&mut self, out: &mut [u8]) -> Option<usize> {
        self.hk.downlink_mut().pop_packet(out)
    }

    /// Reports waiting for the link.
    pub fn downlink_len(&self) -> usize {
        self.hk.downlink().len()
    }

    /// Reports dropped from the full downlink queue since start.
    pub fn downlink_dropped(&self) -> u32 {
        self.hk.downlink().dropped()
    }

    /// Queues one uplinked packet for the next slow cycle; `false` if the queue is full: then
    /// the packet is dropped, counted, and refused at the next slow cycle with a PUS 1,2
    /// acceptance failure ([`Reject::UplinkFull`]) and a `command_rejected` event, so that the
    /// ground hears of every command not executed (past [`UPLINK_OVERFLOW`] refusals waiting,
    /// it is only counted: [`FlightSoftware::uplink_dropped`]).
    pub fn uplink(&mut self, bytes: &[u8]) -> bool {
        self.dispatch.uplink(bytes)
    }

    /// Uplinked packets dropped from the full queue since start.
    pub fn uplink_dropped(&self) -> u32 {
        self.dispatch.uplink_dropped()
    }

    /// The on-board space link's counts into their points, in the order of
    /// [`SPACE_LINK_POINTS`]: the flight computer's link end reports them each tick it carries
    /// frames. With `first` (its first such tick in the run) their housekeeping structure
    /// ([`SPACE_LINK_SID`]) is switched on, as `hk_enable` would; over bare packets it is never
    /// called and the structure stays off.
    pub fn space_link_counts(&mut self, counts: [u32; SPACE_LINK_POINTS.len()], first: bool) {
        for (p, c) in SPACE_LINK_POINTS.into_iter().zip(counts) {
            self.tlm.set(p, f64::from(c));
        }
        if first {
            self.hk.enable(SPACE_LINK_SID);
        }
    }

    /// The laboratory link's refusals into their points, in the order of [`LAB_LINK_POINTS`]:
    /// the flight computer's node reports them before each tick it runs. Their housekeeping
    /// structure ([`LAB_LINK_SID`]) is switched on when the first count leaves zero, as
    /// `hk_enable` would (the ground may switch it off again); a clean link never sends it.
    pub fn lab_link_counts(&mut self, counts: [u32; LAB_LINK_POINTS.len()]) {
        let clean = LAB_LINK_POINTS.iter().all(|&p| self.tlm.get(p) == 0.0);
        for (p, c) in LAB_LINK_POINTS.into_iter().zip(counts) {
            self.tlm.set(p, f64::from(c));
        }
        if clean && counts.iter().any(|&c| c > 0) {
            self.hk.enable(LAB_LINK_SID);
        }
    }
}

/// Representative calibration for tests and bring-up: 12-bit-ish scales (assumed values).
pub const TEST_CALIBRATION: Calibration = Calibration {
    angle_rad_per_count: 1e-4,
    rate_rad_s_per_count: 1e-3,
    motor_nm_per_count: [1e-3; JOINT_COUNT],
    pressure_pa_per_count: 500.0,
    battery_v_per_count: 0.01,
};
