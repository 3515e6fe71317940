//! No heap after initialisation: a counting global allocator watches 10 000 fast control cycles
//! (40 000 base ticks) of the flight software in lockstep — scheduler, mode logic, command decoding
//! (good and malformed telecommands), FDIR, housekeeping, events, the downlink's packets, thruster
//! allocation and modulation — and
//! must see zero allocations: with a stand-in controller, with the ARL components in station
//! keeping and a slew, and with them through Capture, the closed-chain carry (squeeze and a move)
//! and Release (tracker, estimator grasp changes, guidance's re-plans, the gripper manager).
//!
//! Runs without the libtest harness so that no other thread allocates while it counts.
//!
//! To extend the loop (e.g. with the real estimator and controller), replace `Stub` in
//! [`Harness`] with the new [`Gnc`] and add any per-tick work to [`Harness::step`].

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use fsw::cmd::Command;
use fsw::exec::{
    ArmCommand, Cycle, EstimatorStatus, FlightSoftware, FswConfig, Gnc, GncOutput, TEST_CALIBRATION,
};
use fsw::fdir::FdirConfig;
use fsw::gnc::{ArlGnc, GncConfig, KnownObject};
use fsw::hw::{GripperSwitches, JOINT_COUNT, ObjectSighting, Pose2, SensorFrame};
use fsw::modes::Mode;
use fsw::node::{
    FlightConfig, KEY_LEN, LinkKey, MAX_MESSAGE, NoMeter, Node, RunSummary, TickMessage, Trailer,
    Transport, decode_reply, encode_stop,
};
use fsw::params::ParamId;
use fsw::propulsion::Propulsion;
use fsw::pus::{
    FSW_APID, MessageTypeId, Report, Stage, TC_MAX_LEN, TM_MAX_LEN, TimeOrigin, UPLINK_MAX_LEN,
    decode_tm, encode_insert, encode_tc as encode, encode_tc_raw,
};
use fsw::thrusters::{ThrusterGeometry, Wrench};
use fsw::time::{Clock, Instant, LockstepClock};
use fsw::tlm::Telemetry;

/// The flight clock's origin on the mission's time scale (2026-01-01 in TAI since 1970): the
/// stand-in run's and its scheduled command's.
const ORIGIN: TimeOrigin = TimeOrigin(1_767_225_637_000_000_000);

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// A stand-in controller that does real arithmetic on the inputs: a PD on a made-up base pose
/// error from the vision packet, and torques that sweep with time.
struct Stub;

impl Gnc for Stub {
    fn fast(
        &mut self,
        ctx: &Cycle<'_>,
        propulsion: &mut Propulsion,
        _: &mut Telemetry,
    ) -> GncOutput {
        let status = Stub::estimate(ctx);
        propulsion.observe(status.base.theta, status.unmodelled_wrench, ctx.dt);
        let demand = ctx.mode.thrusters_enabled().then(|| Stub::base_wrench(ctx));
        let thrust = propulsion.plan(ctx.tick, demand);
        GncOutput {
            status,
            demand,
            thrust,
            arms: Stub::arms(ctx, &thrust),
        }
    }
}

impl Stub {
    fn estimate(ctx: &Cycle<'_>) -> EstimatorStatus {
        EstimatorStatus {
            healthy: true,
            innovation: 1e-3,
            target_tracked: true,
            accel_expected: [ctx.last_thrust.fx / 50.0, ctx.last_thrust.fy / 50.0],
            accel_observed: Some([ctx.last_thrust.fx / 50.0, ctx.last_thrust.fy / 50.0]),
            slew_complete: false,
            ..EstimatorStatus::default()
        }
    }

    fn base_wrench(ctx: &Cycle<'_>) -> Wrench {
        let kp = ctx.params.get(ParamId::StationKpPos);
        let pose = ctx.sensors.vision.base.unwrap_or_default();
        let e = Pose2 {
            x: 0.001 - pose.x,
            y: -0.001 - pose.y,
            theta: -pose.theta,
        };
        Wrench::new(50.0 * kp * e.x, 50.0 * kp * e.y, 2.0 * e.theta)
    }

    fn arms(ctx: &Cycle<'_>, thrust: &Wrench) -> ArmCommand {
        let t = ctx.now.as_secs_f64();
        let mut torque = [0.0; JOINT_COUNT];
        for (j, tq) in torque.iter_mut().enumerate() {
            *tq = 0.5 * libm::sin(t + j as f64) + 0.01 * thrust.tz;
        }
        ArmCommand {
            torque,
            seat_request: 0,
        }
    }
}

/// A telecommand in an uplink buffer of the longest the uplink carries.
fn pk(p: impl AsRef<[u8]>) -> [u8; UPLINK_MAX_LEN] {
    let p = p.as_ref();
    let mut b = [0u8; UPLINK_MAX_LEN];
    b[..p.len()].copy_from_slice(p);
    b
}

/// In a script, sends the telecommand's whole length (as its header declares it).
const PACKET_LEN: usize = 0;

const _: () = assert!(TC_MAX_LEN == 24);

/// The loop under test.
struct Harness<C: Gnc> {
    fsw: FlightSoftware<C>,
    clock: LockstepClock,
    sensors: SensorFrame,
    /// Uplink script: (tick, packet, length sent).
    script: Vec<(u64, [u8; UPLINK_MAX_LEN], usize)>,
    /// An object for vision to see, and the ticks over which both grippers read seated.
    object: Option<(Pose2, core::ops::Range<u64>)>,
    /// Modes the flight software was in (bit per mode).
    modes_seen: u16,
    frames: u64,
    valve_ticks: u64,
    events: u64,
    responses: u64,
    tlm_bytes: u64,
    undecodable: u64,
}

impl<C: Gnc> Harness<C> {
    fn new(controller: C) -> Self {
        Self::with_script(controller, Self::station_script(), None)
    }

    /// Station keeping, a slew, malformed packets, parameters: the first run's script.
    fn station_script() -> Vec<(u64, [u8; UPLINK_MAX_LEN], usize)> {
        let mut bad_crc = encode(90, &Command::NoOp {});
        bad_crc[7] ^= 1;
        vec![
            (
                50,
                pk(encode(1, &Command::SetMode { mode: Mode::Idle })),
                PACKET_LEN,
            ),
            (
                60,
                pk(encode(
                    2,
                    &Command::set_station_point(Pose2 {
                        x: 0.001,
                        y: -0.001,
                        theta: 0.0,
                    }),
                )),
                PACKET_LEN,
            ),
            (
                150,
                pk(encode(
                    3,
                    &Command::SetMode {
                        mode: Mode::StationKeep,
                    },
                )),
                PACKET_LEN,
            ),
            (160, pk(bad_crc), PACKET_LEN),
            (
                170,
                pk(encode_tc_raw(
                    FSW_APID,
                    4,
                    MessageTypeId::new(8, 1),
                    &[0x55],
                )),
                PACKET_LEN,
            ),
            (180, pk(encode(5, &Command::NoOp {})), 10),
            (190, pk(encode(6, &Command::NoOp {})), 24),
            // A noop scheduled on board for 2 s (PUS 11,4), released by the slow cycle.
            (
                1_000,
                pk(encode_insert(
                    12,
                    ORIGIN,
                    &[(
                        Instant::from_nanos(2_000_000_000),
                        &encode(13, &Command::NoOp {}),
                    )],
                )
                .unwrap()),
                PACKET_LEN,
            ),
            (
                5_000,
                pk(encode(
                    7,
                    &Command::SetParam {
                        param: ParamId::AllocGasWeight,
                        value: 0.5,
                    },
                )),
                PACKET_LEN,
            ),
            (
                9_000,
                pk(encode(8, &Command::SetSqueeze { force: 1.0 })),
                PACKET_LEN,
            ),
            (
                20_000,
                pk(encode(9, &Command::SetMode { mode: Mode::Slew })),
                PACKET_LEN,
            ),
            (
                30_000,
                pk(encode(
                    10,
                    &Command::SetMode {
                        mode: Mode::StationKeep,
                    },
                )),
                PACKET_LEN,
            ),
            (
                35_000,
                pk(encode(11, &Command::SetMode { mode: Mode::Idle })),
                PACKET_LEN,
            ),
        ]
    }

    /// Capture, both grippers seated, TwoArmCarry with a squeeze and a move, Release: every
    /// component of the real controller (tracker, guidance's re-plans, the closed chain, the
    /// gripper manager) in the loop.
    fn capture_script() -> Vec<(u64, [u8; UPLINK_MAX_LEN], usize)> {
        let mode = |seq, m| (pk(encode(seq, &Command::SetMode { mode: m })), PACKET_LEN);
        let at = |t, (b, l): ([u8; UPLINK_MAX_LEN], usize)| (t, b, l);
        let param = |seq, id, value| {
            (
                pk(encode(seq, &Command::SetParam { param: id, value })),
                PACKET_LEN,
            )
        };
        vec![
            at(50, mode(1, Mode::Idle)),
            at(
                60,
                (
                    pk(encode(2, &Command::set_station_point(Pose2::default()))),
                    PACKET_LEN,
                ),
            ),
            // The stand-in world does not move with the thrust, nor its joints with the
            // torques: let the estimator, the thruster monitor and the dead-motor monitor (which
            // judges no motor driven below the full torque limit) tolerate it, so the modes run
            // their course.
            at(70, param(8, ParamId::EstimatorInnovationLimit, 1.0)),
            at(80, param(9, ParamId::ThrusterAnomalyAccel, 1.0)),
            at(90, param(10, ParamId::MotorDriveMin, 2.0)),
            at(150, mode(3, Mode::StationKeep)),
            at(1_000, mode(4, Mode::Capture)),
            at(
                12_000,
                (
                    pk(encode(5, &Command::SetSqueeze { force: 2.0 })),
                    PACKET_LEN,
                ),
            ),
            at(
                14_000,
                (
                    pk(encode(
                        6,
                        &Command::move_object(fsw::cmd::ObjectMove {
                            dx: 0.05,
                            dy: -0.03,
                            dtheta: 0.1,
                            duration: 6.0,
                        }),
                    )),
                    PACKET_LEN,
                ),
            ),
            at(25_000, mode(7, Mode::Release)),
        ]
    }

    fn with_script(
        controller: C,
        script: Vec<(u64, [u8; UPLINK_MAX_LEN], usize)>,
        object: Option<(Pose2, core::ops::Range<u64>)>,
    ) -> Self {
        let config = FswConfig {
            epoch: Instant::EPOCH,
            origin: ORIGIN,
            time_reports: 0,
            geometry: ThrusterGeometry::square_pairs(0.25, 1.0).unwrap(),
            calibration: TEST_CALIBRATION,
            fdir: FdirConfig::with_joint_limits([(-2.5, 2.5); JOINT_COUNT]),
        };
        let mut sensors = SensorFrame {
            tank_pressure_adc: 2000,
            battery_voltage_adc: 2400,
            ..SensorFrame::default()
        };
        sensors.vision.base = Some(Pose2::default());
        Self {
            fsw: FlightSoftware::new(config, controller).unwrap(),
            clock: LockstepClock::new(Instant::EPOCH),
            sensors,
            script,
            object,
            modes_seen: 0,
            frames: 0,
            valve_ticks: 0,
            events: 0,
            responses: 0,
            tlm_bytes: 0,
            undecodable: 0,
        }
    }

    /// One base tick: feed the sensors and uplink, run the flight software, drain its outputs.
    fn step(&mut self, k: u64) {
        // The plant's stand-in: vision at 25 Hz with a small drift, joint sensors moving.
        if k.is_multiple_of(40) {
            self.sensors.vision.seq += 1;
            self.sensors.vision.stamp = self.clock.now();
            let t = self.clock.now().as_secs_f64();
            self.sensors.vision.base = Some(Pose2 {
                x: 0.002 * libm::sin(t),
                y: 0.002 * libm::cos(t),
                theta: 0.001,
            });
        }
        if let Some((pose, seated)) = &self.object {
            if k.is_multiple_of(40) {
                self.sensors.vision.objects[0] = Some(ObjectSighting { id: 3, pose: *pose });
            }
            for g in &mut self.sensors.grippers {
                let on = seated.contains(&k);
                *g = GripperSwitches {
                    retracted: !on,
                    extended: on,
                    engaged: on,
                };
            }
        }
        self.sensors.seq = k as u32;
        self.sensors.stamp = self.clock.now();
        self.sensors.joint_angle_adc = [(k % 1000) as i16, 0, -((k % 700) as i16), 5];
        for (t, bytes, len) in &self.script {
            if *t == k {
                let declared = usize::from(u16::from_be_bytes([bytes[4], bytes[5]])) + 7;
                let n = if *len == PACKET_LEN { declared } else { *len };
                self.fsw.uplink(&bytes[..n]);
            }
        }
        self.clock.set(self.fsw.next_release_time());
        if let Some(f) = self.fsw.tick(&self.clock, &self.sensors) {
            self.frames += 1;
            self.valve_ticks += u64::from(f.valves != 0);
        }
        self.modes_seen |= 1 << (self.fsw.mode() as u16);
        let mut buf = [0u8; TM_MAX_LEN];
        while let Some(n) = self.fsw.downlink(&mut buf) {
            self.tlm_bytes += n as u64;
            match decode_tm(&buf[..n], TimeOrigin(0)).map(|t| t.report) {
                Ok(Report::Event(_)) => self.events += 1,
                Ok(Report::Verification {
                    stage: Stage::Accepted,
                    ..
                }) => self.responses += 1,
                Ok(_) => {}
                Err(_) => self.undecodable += 1,
            }
        }
    }
}

/// The plant's side of a link, made up as it goes without allocating: the config message, then
/// `ticks` tick messages (sensor frames from a stand-in world, the station script's packets, a
/// frame lost every 500 ticks), then a stop; the replies are read back and counted.
struct ScriptedLink {
    config: [u8; MAX_MESSAGE],
    config_len: usize,
    script: Vec<(u64, [u8; UPLINK_MAX_LEN], usize)>,
    sent: u64,
    ticks: u64,
    replies: u64,
    frames: u64,
    events: u64,
    done: bool,
    key: LinkKey,
}

/// The session the script proposes; the node's nonce is 0, so it is the run's.
const SESSION: u64 = 1;

impl Transport for ScriptedLink {
    type Error = ();
    fn recv(&mut self, buf: &mut [u8]) -> Result<usize, ()> {
        // Each message sealed as the plant side seals it: config 0, ticks 1.., the stop last.
        let n = self.message(buf)?;
        let counter = u32::try_from(self.sent - 1).map_err(|_| ())?;
        self.key.seal(
            buf.get_mut(..n).ok_or(())?,
            Trailer {
                session: SESSION,
                counter,
            },
        );
        Ok(n)
    }
    fn send(&mut self, msg: &[u8]) -> Result<(), ()> {
        self.answered(msg);
        Ok(())
    }
}

impl ScriptedLink {
    /// The next message of the script, unsealed; `Err` past the stop.
    fn message(&mut self, buf: &mut [u8]) -> Result<usize, ()> {
        if self.sent == 0 {
            self.sent = 1;
            buf[..self.config_len].copy_from_slice(&self.config[..self.config_len]);
            return Ok(self.config_len);
        }
        let k = self.sent - 1;
        self.sent += 1;
        if k == self.ticks {
            return encode_stop(buf).map_err(|_| ());
        }
        if k > self.ticks {
            return Err(());
        }
        let stamp = Instant::from_nanos(k * 1_000_000);
        let mut sensors = SensorFrame {
            seq: k as u32 + 1,
            stamp,
            tank_pressure_adc: 2000,
            battery_voltage_adc: 1200,
            joint_angle_adc: [(k % 1000) as i16, 0, -((k % 700) as i16), 5],
            ..SensorFrame::default()
        };
        sensors.vision.seq = (k / 40) as u32;
        sensors.vision.stamp = Instant::from_nanos(k / 40 * 40_000_000);
        sensors.vision.base = Some(Pose2 {
            x: 0.002 * libm::sin(k as f64 * 1e-3),
            y: 0.0,
            theta: 0.001,
        });
        let wire = sensors.to_wire();
        let mut uplink: [&[u8]; 1] = [&[]];
        let mut n = 0;
        for (t, bytes, len) in &self.script {
            if *t == k {
                let declared = usize::from(u16::from_be_bytes([bytes[4], bytes[5]])) + 7;
                let len = if *len == PACKET_LEN { declared } else { *len };
                uplink[0] = &bytes[..len.min(bytes.len())];
                n = 1;
            }
        }
        TickMessage {
            stamp,
            sensors: (k % 500 != 499).then_some(&wire[..]),
            uplink: &uplink[..n],
            grant: 1,
            frames: false,
        }
        .encode(buf)
        .map_err(|_| ())
    }

    fn answered(&mut self, msg: &[u8]) {
        if let Ok(r) = decode_reply(msg) {
            self.replies += 1;
            self.frames += u64::from(r.actuators.is_some());
            for p in r.telemetry() {
                if let Ok(Report::Event(_)) = decode_tm(p, TimeOrigin(0)).map(|t| t.report) {
                    self.events += 1;
                }
            }
        } else if RunSummary::decode(msg).is_ok() {
            self.done = true;
        }
    }
}

/// The flight computer's loop ([`Node::serve`]) from its configuration to the stop, with the
/// counter on; returns the allocations seen, the link and the summary.
fn count_node_allocations() -> (usize, ScriptedLink, RunSummary) {
    let geometry = ThrusterGeometry::square_pairs(0.25, 1.0).unwrap();
    let config = FlightConfig {
        epoch: Instant::EPOCH,
        origin: TimeOrigin(0),
        time_reports: 0,
        jets: *geometry.thrusters(),
        calibration: TEST_CALIBRATION,
        fdir: FdirConfig::with_joint_limits([(-2.5, 2.5); JOINT_COUNT]),
        params: heapless::Vec::new(),
        control: GncConfig::new(dynamics::arl::ArlParams::representative()),
    };
    let mut link = ScriptedLink {
        config: [0; MAX_MESSAGE],
        config_len: 0,
        script: Harness::<ArlGnc>::station_script(),
        sent: 0,
        ticks: 40_000,
        replies: 0,
        frames: 0,
        events: 0,
        done: false,
        key: LinkKey::new(&[0x42; KEY_LEN]),
    };
    link.config_len = config.encode(&mut link.config).unwrap();
    let mut node = Box::new(Node::new());
    node.set_key(LinkKey::new(&[0x42; KEY_LEN]), 0);
    ALLOCS.store(0, Ordering::SeqCst);
    COUNTING.store(true, Ordering::SeqCst);
    let summary = node.serve(&mut link, &mut NoMeter);
    COUNTING.store(false, Ordering::SeqCst);
    let allocs = ALLOCS.load(Ordering::SeqCst);
    (allocs, link, summary.unwrap())
}

/// Runs 40 000 base ticks with the counter on; returns the allocations seen.
fn count_allocations<C: Gnc>(h: &mut Harness<C>, mut each: impl FnMut(&Harness<C>)) -> usize {
    // Warm-up outside the count: anything lazily set up by the test process itself.
    h.step(0);
    ALLOCS.store(0, Ordering::SeqCst);
    COUNTING.store(true, Ordering::SeqCst);
    let ticks = 40_000u64; // 10 000 fast cycles at 250 Hz on the 1 kHz base
    for k in 1..=ticks {
        h.step(k);
        each(h);
    }
    COUNTING.store(false, Ordering::SeqCst);
    ALLOCS.load(Ordering::SeqCst)
}

fn main() {
    // The counter itself works: one allocation seen, then reset.
    COUNTING.store(true, Ordering::SeqCst);
    drop(std::hint::black_box(Vec::<u8>::with_capacity(8)));
    assert_eq!(ALLOCS.swap(0, Ordering::SeqCst), 1);
    COUNTING.store(false, Ordering::SeqCst);

    let mut h = Harness::new(Stub);
    let allocs = count_allocations(&mut h, |_| {});
    let fast = h.fsw.scheduler().stats(fsw::exec::FAST).unwrap();
    println!(
        "no_alloc (stand-in controller): {} base ticks, {} fast cycles, {} ticks with valves open, {} events, {} acceptance reports, {} telemetry bytes, final mode {:?}: {} allocations",
        h.frames,
        fast.runs,
        h.valve_ticks,
        h.events,
        h.responses,
        h.tlm_bytes,
        h.fsw.mode(),
        allocs
    );
    let ok_stub = allocs == 0
        && fast.runs >= 10_000
        && h.valve_ticks > 0
        && h.responses == 14
        && h.undecodable == 0
        && h.fsw.mode() == Mode::Idle;

    // The real estimator and computed-torque controller (augmented Jacobian, recursion).
    let model = dynamics::arl::ArlParams::representative();
    let arl = ArlGnc::new(GncConfig::new(model)).unwrap();
    let mut h = Harness::new(arl);
    let mut solves = 0u64;
    let allocs_arl = count_allocations(&mut h, |h| {
        if h.fsw.gnc().telemetry().arms.rcond > 0.0 {
            solves += 1;
        }
    });
    let fast = h.fsw.scheduler().stats(fsw::exec::FAST).unwrap();
    println!(
        "no_alloc (ARL controller): {} fast cycles, {} base ticks after a computed-torque solve, final mode {:?}: {} allocations",
        fast.runs,
        solves,
        h.fsw.mode(),
        allocs_arl
    );
    let ok_arl = allocs_arl == 0 && fast.runs >= 10_000 && solves > 1_000;

    // The same components through Capture, the closed-chain carry and Release, with a bar in
    // view and both grippers seated from 3 s to 26 s.
    let mut cfg = GncConfig::new(model);
    cfg.object = Some(KnownObject {
        params: dynamics::arl::ObjectParams {
            inertial: dynamics::Inertial {
                mass: 4.0,
                com: dynamics::Vector2::zeros(),
                inertia: 0.065,
            },
            cups: [
                dynamics::Vector2::new(-0.098, 0.146),
                dynamics::Vector2::new(0.002, -0.176),
            ],
        },
        cups: 2,
    });
    let bar = Pose2 {
        x: 0.75,
        y: 0.05,
        theta: 0.0,
    };
    let mut h = Harness::with_script(
        ArlGnc::new(cfg).unwrap(),
        Harness::<ArlGnc>::capture_script(),
        Some((bar, 3_000..26_000)),
    );
    let allocs_capture = count_allocations(&mut h, |_| {});
    let want = [
        Mode::StationKeep,
        Mode::Capture,
        Mode::TwoArmCarry,
        Mode::Release,
    ];
    let flew_all = want.iter().all(|m| h.modes_seen & (1 << (*m as u16)) != 0);
    println!(
        "no_alloc (ARL controller, capture and carry): modes seen {:#010b}, final mode {:?}: {} allocations",
        h.modes_seen,
        h.fsw.mode(),
        allocs_capture
    );
    let ok_capture = allocs_capture == 0 && flew_all;

    // The flight computer's whole loop, as fsw-node and the firmware run it: booting from the
    // config message, every tick message decoded, every reply encoded.
    let (allocs_node, link, summary) = count_node_allocations();
    println!(
        "no_alloc (flight computer loop): {} replies, {} actuator frames, {} events, {} sensor frames lost, done {}: {} allocations",
        link.replies, link.frames, link.events, summary.lost, link.done, allocs_node
    );
    let ok_node = allocs_node == 0
        && link.done
        && link.replies == 40_000
        && link.frames == 40_000
        && summary.lost == 79
        && link.events > 0;

    let ok = ok_stub && ok_arl && ok_capture && ok_node;
    let verdict = |ok: bool| if ok { "ok" } else { "FAILED" };
    println!("test no_alloc_stand_in_controller ... {}", verdict(ok_stub));
    println!("test no_alloc_arl_controller ... {}", verdict(ok_arl));
    println!(
        "test no_alloc_capture_and_carry ... {}",
        verdict(ok_capture)
    );
    println!(
        "test no_alloc_flight_computer_loop ... {}",
        verdict(ok_node)
    );
    let passed =
        usize::from(ok_stub) + usize::from(ok_arl) + usize::from(ok_capture) + usize::from(ok_node);
    println!("{passed} passed, {} failed", 4 - passed);
    if !ok {
        std::process::exit(1);
    }
}
