//! The ground station at the far end of a lossy, noisy, narrow link: every telecommand executes
//! exactly once with its whole verification trail, the downlink's gaps are what the channel
//! lost or damaged, and housekeeping is thinned on board with the overflow counted and evented.

use freeflyer::ground::{Channel, ChannelConfig, GroundStation, LinkConfig};
use freeflyer::run::exchange;
use freeflyer::sim::Simulation;
use fsw::cmd::Command;
use fsw::events::EventArgs;
use fsw::modes::Mode;
use fsw::params::ParamId;
use fsw::tlm::Point;
use plant::{PlantConfig, RobotSpec, Scenario};

/// The simulation with the ground on the far end of a link.
pub struct GroundLink {
    /// The robot and its flight software.
    pub sim: Simulation,
    /// The ground station.
    pub ground: GroundStation,
    /// Ground to flight.
    pub up: Channel,
    /// Flight to ground.
    pub down: Channel,
}

impl GroundLink {
    /// Connects `sim` to `ground` through `link`, its random draws from `seed`.
    pub fn new(sim: Simulation, ground: GroundStation, link: LinkConfig, seed: u64) -> Self {
        let ground = ground.with_origin(sim.time_origin());
        Self {
            sim,
            ground,
            up: Channel::new(link.uplink, seed),
            down: Channel::new(link.downlink, seed ^ 0xD0_57_11_4E),
        }
    }

    /// Sends `cmd` now.
    pub fn send(&mut self, cmd: &Command) -> u16 {
        let now = self.sim.time().as_secs_f64();
        self.ground.send(now, cmd, &mut self.up)
    }

    /// One base tick ([`exchange`]); the ground reads what came down.
    pub fn step(&mut self) {
        let mut arrived = Vec::new();
        exchange(
            &mut self.sim,
            &mut self.ground,
            &mut self.up,
            &mut self.down,
            &mut arrived,
        );
    }

    /// Steps until `t` (s, plant clock).
    pub fn run_until(&mut self, t: f64) {
        while self.sim.time().as_secs_f64() < t {
            self.step();
        }
    }
}

#[test]
fn every_command_executes_once_over_a_lossy_link() {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let sim = Simulation::new(&spec, &Scenario::default(), &PlantConfig::default(), |c| c).unwrap();
    let link = LinkConfig {
        uplink: ChannelConfig {
            bandwidth: 9600.0,
            latency: 0.05,
            loss: 0.3,
            bit_error_rate: 1e-5,
        },
        // About 600 B/s: less than the default housekeeping wants.
        downlink: ChannelConfig {
            bandwidth: 4800.0,
            latency: 0.05,
            loss: 0.05,
            bit_error_rate: 1e-5,
        },
    };
    let mut g = GroundLink::new(sim, GroundStation::new(1.0, 8), link, 42);
    let timeline = [
        (0.2, Command::SetMode { mode: Mode::Idle }),
        (0.5, Command::NoOp {}),
        (
            0.7,
            Command::ReportParam {
                param: ParamId::TorqueLimit,
            },
        ),
        (
            0.9,
            Command::HkInterval {
                structure: 2,
                interval: 0.5,
            },
        ),
        (
            1.1,
            Command::SetParam {
                param: ParamId::GasLowPressure,
                value: 4e5,
            },
        ),
        (1.3, Command::NoOp {}),
        (1.5, Command::HkDisable { structure: 2 }),
        (1.7, Command::HkEnable { structure: 2 }),
        (
            2.0,
            Command::SetStationPoint {
                x: 0.0,
                y: 0.0,
                theta: 0.0,
            },
        ),
        (2.2, Command::ClearFaults {}),
        (2.4, Command::ResetStats {}),
    ];
    for (t, c) in &timeline {
        g.run_until(*t);
        g.send(c);
    }
    g.run_until(14.0);

    // On board, each ran once: the flight software's own count of executed telecommands.
    let executed = g
        .sim
        .local()
        .expect("in process")
        .telemetry()
        .get(Point::CmdAccepted);
    assert_eq!(executed, timeline.len() as f64);
    assert_eq!(g.sim.local().expect("in process").mode(), Mode::Idle);
    assert_eq!(
        g.sim
            .local()
            .expect("in process")
            .params()
            .get(ParamId::GasLowPressure),
        4e5
    );
    // The ground saw each one completed, after acceptance and start, and resent some.
    let g_ = &g.ground;
    assert_eq!(g_.tracked.len(), timeline.len());
    // A report the downlink lost is not sent again (PUS has no retransmission of telemetry):
    // the completion, known directly or from a resend's repeat, implies the stages before it.
    let mut missing = 0;
    for (seq, t) in &g_.tracked {
        assert!(t.failed.is_none(), "{seq}: {t:?}");
        let c = t
            .completed
            .unwrap_or_else(|| panic!("{seq} never completed: {t:?}"));
        // A lost stage's report is implied by the next one that came.
        let s = t.started.unwrap_or(c);
        let a = t.accepted.unwrap_or(s);
        assert!(a <= s && s <= c && t.sent[0] < a, "{seq}: {t:?}");
        missing += usize::from(t.accepted.is_none()) + usize::from(t.started.is_none());
    }
    let resent = g_.tracked.values().filter(|t| t.sent.len() > 1).count();
    assert!(resent > 0, "a 30 % uplink loss forces resends");
    assert!(g_.tracked.values().any(|t| t.by_repeat) || resent > 0);
    // And its downlinked count agrees with the flight software's.
    assert_eq!(g_.point(Point::CmdAccepted), Some(executed));

    // Gaps: exactly the packets the downlink lost or damaged, below the last one received.
    let highest = g_.highest.unwrap();
    let damaged = g
        .down
        .damaged()
        .iter()
        .filter(|s| u64::from(**s) <= highest)
        .count() as u32;
    assert_eq!(g_.gaps, damaged);
    assert!(
        missing <= damaged as usize,
        "{missing} reports missing, {damaged} packets damaged"
    );
    let stats = g.down.stats();
    assert!(stats.lost > 0, "{stats:?}");
    // Housekeeping was thinned on board; the overflow is counted and its event came down.
    let dropped = g.sim.local().expect("in process").downlink_dropped();
    assert!(dropped > 0);
    assert!(
        g_.events
            .iter()
            .any(|e| matches!(e.args, EventArgs::DownlinkOverflow { .. }))
    );
    println!(
        "ground link: {} TCs, {} resent; downlink {} sent, {} lost, {} corrupted, {} gaps, \
         {} HK reports, {} dropped on board",
        g_.tracked.len(),
        resent,
        stats.sent,
        stats.lost,
        stats.corrupted,
        g_.gaps,
        g_.hk_reports,
        dropped
    );
}

/// A timeline uploaded ahead over the same lossy link: the inserts are resent until verified
/// and each executes once, so every scheduled command runs once, at its time.
#[test]
fn a_timeline_uploaded_ahead_executes_once_at_its_times() {
    // Which inserts a 30 % loss takes depends on the draws, and so on every byte of the
    // packets: fly seeds until one loses an insert (about two in three do), each seed checked
    // in full, so the resend path is always exercised.
    let resent_by_seed: Vec<usize> = (42..52)
        .scan(false, |seen, seed| {
            (!*seen).then(|| {
                let resent = fly_a_timeline_uploaded_ahead(seed);
                *seen = resent > 0;
                resent
            })
        })
        .collect();
    assert!(
        resent_by_seed.last().is_some_and(|&r| r > 0),
        "no insert lost over ten seeds of a 30 % uplink loss: {resent_by_seed:?}"
    );
}

/// One upload-ahead run on `seed`'s draws; the inserts it had to resend.
fn fly_a_timeline_uploaded_ahead(seed: u64) -> usize {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let sim = Simulation::new(&spec, &Scenario::default(), &PlantConfig::default(), |c| c).unwrap();
    let lossy = ChannelConfig {
        bandwidth: 9600.0,
        latency: 0.05,
        loss: 0.3,
        bit_error_rate: 1e-5,
    };
    let link = LinkConfig {
        uplink: lossy,
        downlink: ChannelConfig {
            loss: 0.02,
            ..lossy
        },
    };
    let mut g = GroundLink::new(sim, GroundStation::new(1.0, 8), link, seed);
    // Due from 4 s: after an insert lost on the way has been resent.
    let timeline: Vec<(f64, Command)> = [
        Command::SetMode { mode: Mode::Idle },
        Command::NoOp {},
        Command::SetParam {
            param: ParamId::GasLowPressure,
            value: 4e5,
        },
        Command::HkDisable { structure: 2 },
        Command::HkEnable { structure: 2 },
        Command::ReportParam {
            param: ParamId::TorqueLimit,
        },
        Command::NoOp {},
        Command::ClearFaults {},
        Command::ResetStats {},
        Command::NoOp {},
    ]
    .into_iter()
    .enumerate()
    .map(|(i, c)| (4.0 + 0.3 * i as f64, c))
    .collect();
    let seqs = g.ground.upload(0.0, &timeline, &mut g.up);
    assert_eq!(seqs.len(), timeline.len());
    let mut inserts: Vec<u16> = seqs.iter().map(|(_, i)| *i).collect();
    inserts.dedup();
    // Chunked to the uplink's packet limit: more than one insert, none over it.
    assert!(inserts.len() > 1, "{inserts:?}");
    for i in &inserts {
        assert!(g.ground.tracked[i].bytes.len() <= fsw::pus::UPLINK_MAX_LEN);
    }
    g.run_until(4.0 - 0.01);
    let fsw = g.sim.local().expect("in process");
    assert_eq!(fsw.mode(), Mode::Safe, "nothing released before its time");
    assert_eq!(fsw.time_schedule().len(), timeline.len());
    g.run_until(12.0);
    let fsw = g.sim.local().expect("in process");
    // Each insert and each scheduled command executed once on board.
    assert_eq!(
        fsw.telemetry().get(Point::CmdAccepted),
        (inserts.len() + timeline.len()) as f64
    );
    assert_eq!(fsw.mode(), Mode::Idle);
    assert_eq!(fsw.params().get(ParamId::GasLowPressure), 4e5);
    assert!(fsw.time_schedule().is_empty());
    let resent: usize = inserts
        .iter()
        .map(|i| g.ground.tracked[i].sent.len() - 1)
        .sum();
    for i in &inserts {
        let t = &g.ground.tracked[i];
        assert!(t.completed.is_some() && t.failed.is_none(), "{i}: {t:?}");
    }
    // The ground heard each scheduled command at its release, never before; none failed.
    for ((seq, _), (at, _)) in seqs.iter().zip(&timeline) {
        let t = &g.ground.tracked[seq];
        assert_eq!(t.scheduled.map(|s| s.0), Some(*at));
        assert_eq!(t.sent.len(), 1, "never sent alone");
        let heard = [t.accepted, t.started, t.completed].into_iter().flatten();
        let first = heard.fold(f64::INFINITY, f64::min);
        assert!(first >= *at && first < at + 0.5, "{seq}: {t:?}");
        assert!(t.failed.is_none(), "{seq}: {t:?}");
    }
    println!(
        "upload ahead, seed {seed}: {} commands in {} inserts, {resent} insert resends",
        timeline.len(),
        inserts.len()
    );
    resent
}
