//! The lossy-link scenario flown over the space link (TC and TM frames, COP-1, SDLS) and over
//! bare packets, and a forged and a replayed frame sent at the robot mid-run.

use freeflyer::run::{Run, RunOptions, Verdict};
use freeflyer::scenario::{ScenarioFile, SpaceLinkMode};
use freeflyer::spacelink::{TEST_KEY, onboard_counts, uplink_sa};
use fsw::protocol::frames::sdls::SecurityAssociation;
use fsw::protocol::frames::tc::{self, FrameType};
use plant::RobotSpec;

fn build(mode: SpaceLinkMode) -> Run {
    build_seed(mode, 1)
}

fn build_seed(mode: SpaceLinkMode, seed: u64) -> Run {
    let spec = RobotSpec::from_toml_str(plant::ROBOT_TOML, "robot.toml").unwrap();
    let mut file = ScenarioFile::builtin("lossy-link").unwrap().unwrap();
    file.ground_link.space_link = mode;
    Run::new(
        file,
        &spec,
        &RunOptions {
            seed,
            duration: None,
        },
    )
    .unwrap()
}

/// Every timeline command completed, none failed: their number.
fn completed(run: &Run) -> usize {
    let g = &run.ground;
    for (seq, t) in &g.tracked {
        assert!(t.failed.is_none() && t.completed.is_some(), "{seq}: {t:?}");
    }
    g.tracked.len()
}

#[test]
fn lossy_link_over_cop1_executes_every_command_once() {
    let mut bare = build(SpaceLinkMode::Packets);
    bare.run_to_end();
    let mut framed = build(SpaceLinkMode::Frames);
    framed.run_to_end();
    let commands = framed.file.timeline.len();
    let s = framed.space_link().unwrap().stats();
    // The robot's end counts on the flight computer; the ground knows them from housekeeping.
    let o = onboard_counts(&framed.ground).expect("space_link housekeeping came down");
    // Frames were lost on the uplink and COP-1 sent them again; nothing was forged.
    assert_eq!((o.bad_auth, o.replayed, s.fop.alerts), (0, 0, 0));
    assert_eq!(o.accepted as usize, s.fop.acknowledged as usize);
    // Over more seeds, frames are lost and COP-1 goes back for them; every run passes.
    let mut lost_and_resent = 0;
    for seed in 2..=6 {
        let mut run = build_seed(SpaceLinkMode::Frames, seed);
        run.run_to_end();
        assert!(run.report(false).passed(), "seed {seed}");
        assert_eq!(completed(&run), commands, "seed {seed}");
        let s = run.space_link().unwrap().stats();
        let o = onboard_counts(&run.ground).unwrap();
        println!(
            "lossy-link, frames, seed {seed}: {} TC frames up ({} lost), {} retransmitted, {} \
             COP-1 timeouts, {} out of sequence on board",
            run.up.stats().sent,
            run.up.stats().lost,
            s.fop.retransmitted,
            s.fop.timeouts,
            o.farm_discarded
        );
        if run.up.stats().lost > 0 && s.fop.retransmitted > 0 {
            lost_and_resent += 1;
        }
    }
    assert!(lost_and_resent > 0, "no seed lost a frame");
    let resends = |r: &Run| -> usize { r.ground.tracked.values().map(|t| t.sent.len() - 1).sum() };
    println!(
        "lossy-link, bare packets: {commands} commands completed, {} packets up ({} lost, {} \
         corrupted), {} PUS resends, {} HK reports",
        bare.up.stats().sent,
        bare.up.stats().lost,
        bare.up.stats().corrupted,
        resends(&bare),
        bare.ground.hk_reports
    );
    println!(
        "lossy-link, frames: {commands} commands completed, {} TC frames up ({} lost, {} \
         corrupted): {} new, {} retransmitted, {} control; {} PUS resends, {} COP-1 timeouts; \
         on board {} taken, {} damaged, {} out of sequence; {} TM frames ({} idle, {} damaged), {} \
         HK reports",
        framed.up.stats().sent,
        framed.up.stats().lost,
        framed.up.stats().corrupted,
        s.fop.sent,
        s.fop.retransmitted,
        s.fop.control,
        resends(&framed),
        s.fop.timeouts,
        o.accepted,
        o.bad_frame,
        o.farm_discarded,
        o.tm_frames,
        s.idle_frames,
        s.tm_bad_frame,
        framed.ground.hk_reports
    );
    for run in [&bare, &framed] {
        let r = run.report(false);
        let failed: Vec<String> = r
            .outcomes
            .iter()
            .filter(|o| o.verdict != Verdict::Pass)
            .map(|o| {
                format!(
                    "{} = {:?} ({}) {}",
                    o.label, o.measured, o.threshold, o.note
                )
            })
            .collect();
        assert!(failed.is_empty(), "{failed:?}");
        assert_eq!(completed(run), commands);
        let executed = run
            .sim
            .local()
            .unwrap()
            .telemetry()
            .get(fsw::tlm::Point::CmdAccepted);
        assert_eq!(executed, commands as f64, "each executed once");
    }
}

#[test]
fn a_forged_and_a_replayed_frame_are_refused_and_change_nothing() {
    let mut clean = build(SpaceLinkMode::Frames);
    clean.run_to_end();
    let mut attacked = build(SpaceLinkMode::Frames);
    // A frame under another key, and the ground's very first frame (its Set V(R) 0 under
    // ARSN 1) sent again bit for bit, once the timeline's commands are done.
    let mut forger = SecurityAssociation::new(&uplink_sa(&[0x5A; 32]), 1000, None);
    let mut genuine = SecurityAssociation::new(&uplink_sa(&TEST_KEY), 1, None);
    let mut forged = [0u8; tc::FRAME_MAX];
    let packet = fsw::pus::encode_tc(
        9000,
        &fsw::cmd::Command::SetMode {
            mode: fsw::modes::Mode::Safe,
        },
    );
    let n = tc::write_secured(FrameType::Bd, 0, &packet, &mut forger, &mut forged).unwrap();
    let mut replay = [0u8; tc::FRAME_MAX];
    let m = tc::write_secured(FrameType::Bc, 0, &[0x82, 0, 0], &mut genuine, &mut replay).unwrap();
    let mut sent = false;
    while !attacked.done() {
        let t = attacked.sim.time().as_secs_f64();
        if !sent && t >= 10.0 {
            attacked.up.send(t, &forged[..n]);
            attacked.up.send(t, &replay[..m]);
            sent = true;
        }
        attacked.step();
    }
    // The ground hears of both from the flight computer's housekeeping.
    let o = onboard_counts(&attacked.ground).unwrap();
    assert_eq!((o.bad_auth, o.replayed), (1, 1), "{o:?}");
    let before = onboard_counts(&clean.ground).unwrap();
    assert_eq!((before.bad_auth, before.replayed), (0, 0), "{before:?}");
    assert_eq!(
        attacked.report(false).passed(),
        clean.report(false).passed(),
        "the verdict is the unattacked run's"
    );
    assert_eq!(
        attacked.sim.digest(),
        clean.sim.digest(),
        "the flight is the unattacked one"
    );
    assert_eq!(completed(&attacked), completed(&clean));
    assert_eq!(
        attacked.sim.local().unwrap().mode(),
        clean.sim.local().unwrap().mode()
    );
}
