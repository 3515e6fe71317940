//! The radio endpoint in a run: a telecommand from outside goes up through the scenario's link,
//! is verified like the ground station's own (and counted in the report), every telemetry packet
//! the ground receives comes out to the outside ground, and the packet files hold them all.

use std::net::UdpSocket;
use std::time::Duration;

use freeflyer::radio::{GroundEndpoint, PacketFiles, Radio};
use freeflyer::run::{Run, RunOptions};
use freeflyer::scenario::ScenarioFile;
use fsw::cmd::Command;
use fsw::modes::Mode;
use fsw::pus::{Report, Stage, decode_tm, encode_tc};
use plant::RobotSpec;

#[test]
fn a_telecommand_from_outside_flies_and_every_packet_goes_out() {
    let ground = UdpSocket::bind("127.0.0.1:0").unwrap();
    ground
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let spec = format!("udp:{},127.0.0.1:0", ground.local_addr().unwrap());
    let radio = Radio::open(GroundEndpoint::parse(&spec, false).unwrap()).unwrap();
    let tc_addr = radio.endpoint().tc;

    let robot = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let file = ScenarioFile::builtin("station-keep").unwrap().unwrap();
    let opts = RunOptions {
        seed: 1,
        duration: Some(3.0),
    };
    let mut run = Run::new(file, &robot, &opts).unwrap();
    let dir = std::env::temp_dir().join(format!("freeflyer-radio-{}", std::process::id()));
    run.attach_packets(PacketFiles::create(&dir).unwrap());
    run.attach_radio(radio);
    run.set_timeline(false);

    // set_mode idle as an outside ground numbers it: count 5.
    let tc = encode_tc(5, &Command::SetMode { mode: Mode::Idle });
    ground.send_to(&tc, tc_addr).unwrap();
    run.run_to_end();
    let report = run.report(false);
    let stats = run.radio().unwrap().stats();
    run.take_packets().unwrap().finish().unwrap();

    // Out to the outside ground: every packet the ground received, in order.
    let mut out = Vec::new();
    let mut buf = [0u8; 2048];
    while let Ok(n) = ground.recv(&mut buf) {
        out.push(buf[..n].to_vec());
    }
    let tm = std::fs::read(dir.join("tm.bin")).unwrap();
    assert_eq!(out.concat(), tm, "datagrams and tm.bin");
    assert_eq!(stats.tm_sent as usize, out.len());
    assert_eq!((stats.tc_received, stats.tc_dropped), (1, 0));
    // Its verification came down: accepted, started, completed, under its own count.
    let stages: Vec<Stage> = out
        .iter()
        .filter_map(|p| {
            match decode_tm(
                p,
                freeflyer::sim::time_origin(freeflyer::sim::DEFAULT_EPOCH_NS),
            )
            .unwrap()
            .report
            {
                Report::Verification {
                    request,
                    stage,
                    result: Ok(()),
                } if request.seq() == 5 => Some(stage),
                _ => None,
            }
        })
        .collect();
    assert_eq!(stages, [Stage::Accepted, Stage::Started, Stage::Completed]);
    // Counted as the ground station's own, and the robot is in Idle.
    assert_eq!(report.commands, (1, 0));
    assert_eq!(report.final_mode, Mode::Idle);
    // tc.bin holds what went up: that telecommand only (the timeline is off).
    assert_eq!(std::fs::read(dir.join("tc.bin")).unwrap(), tc.to_vec());
    let _ = std::fs::remove_dir_all(dir);
}
