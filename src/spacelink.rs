//! The space link as flight systems build it, between the ground station and the robot: the
//! telecommand packets go up in secured TC transfer frames under COP-1, the telemetry packets
//! come down in secured TM transfer frames with FARM-1's CLCW ([`fsw::protocol::frames`]).
//!
//! This is the ground's end: FOP-1 and its two security associations. The robot's end (SDLS,
//! FARM-1, TM framing: [`fsw::node::spacelink`]) runs on the flight computer, wherever it is
//! placed; the radio carries the frames as they are between the link model and the flight
//! computer, which tells the ground of its refusals in housekeeping (structure `space_link`).
//! The link model ([`crate::ground::Channel`]) acts on frames: a lost frame is a gap FARM-1
//! sees and COP-1 fills, a flipped bit fails the frame's CRC (or, where the CRC misses it, its
//! MAC).
//!
//! Keys: one AES-256 key for both directions, each with its own SPI and IV fixed field, from a
//! key file (`fsw-sim --sdls-key-file`: 64 hex digits, mode 0600) or else the built-in
//! [`TEST_KEY`], which is public and named so. The flight computer is given the same key out of
//! band, as the laboratory link's (the harness's `SpaceKey`).
//!
//! The ground restarts COP-1 by itself after an alert (lockout, transmission limit) with an
//! Unlock, going on from the V(R) the CLCW reports: the frames purged are the ones the ground station's own resends
//! (PUS level, [`crate::ground::GroundStation::resend_due`]) recover.

use std::collections::VecDeque;

use fsw::protocol::frames::cop1::{Fop, FopState, FopStats};
use fsw::protocol::frames::onboard::OnboardStats;
pub use fsw::protocol::frames::onboard::{downlink_sa, uplink_sa};
use fsw::protocol::frames::sdls::{KEY_LEN, SaConfig, SdlsError, SecurityAssociation};
use fsw::protocol::frames::tc;
use fsw::protocol::frames::tm::{self, TmError};
use fsw::tlm::Point;

use crate::ground::{Channel, GroundStation, Tapped, Uplink};

pub use fsw::node::spacelink::TEST_KEY;
/// The telecommand packet's error control (PUS-C: CRC-16/CCITT-FALSE).
const PACKET_CRC: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// Frames FOP-1 keeps unacknowledged at most (below FARM-1's positive window half).
pub const FOP_WINDOW: usize = 8;
/// FOP-1's timer T1 (s): above the round trip of the slowest shipped link.
pub const FOP_T1: f64 = 1.0;
/// FOP-1's transmission limit (transmissions of a frame, the first included).
pub const FOP_LIMIT: u32 = 8;
/// Telecommand packets waiting for FOP-1's window at most; more are dropped and counted.
pub const BACKLOG_MAX: usize = 256;

/// The robot's end's counts, as the last `space_link` housekeeping report the ground received
/// gave them (`None` before the first).
pub fn onboard_counts(ground: &GroundStation) -> Option<OnboardStats> {
    let p = |p: Point| ground.point(p).map(|v| v as u32);
    Some(OnboardStats {
        tc_frames: p(Point::SlTcFrames)?,
        accepted: p(Point::SlTcAccepted)?,
        bad_frame: p(Point::SlBadFrame)?,
        bad_auth: p(Point::SlBadAuth)?,
        replayed: p(Point::SlReplayed)?,
        farm_discarded: p(Point::SlFarmDiscarded)?,
        lockouts: p(Point::SlLockouts)?,
        tm_frames: p(Point::SlTmFrames)?,
        ..OnboardStats::default()
    })
}

/// Reads a key file, readable by its owner only: 64 hex digits (whitespace around them
/// allowed), or the key's 32 octets themselves, as Yamcs's SDLS `keyFile` holds it (so that
/// one file keys both ends).
pub fn read_key_file(path: &std::path::Path) -> Result<[u8; KEY_LEN], String> {
    let bad = |why: String| format!("--sdls-key-file {}: {why}", path.display());
    let meta = std::fs::metadata(path).map_err(|e| bad(e.to_string()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = meta.permissions().mode() & 0o777;
        if mode & 0o077 != 0 {
            return Err(bad(format!(
                "mode {mode:03o} lets others read the key; chmod 600 it"
            )));
        }
    }
    if meta.len() > 1024 {
        return Err(bad("longer than a key file (64 hex digits)".into()));
    }
    let bytes = std::fs::read(path).map_err(|e| bad(e.to_string()))?;
    // Yamcs's form: the 32 octets themselves (its `keyFile`), unless they read as text.
    if bytes.len() == KEY_LEN
        && !bytes
            .iter()
            .all(|b| b.is_ascii_hexdigit() || b.is_ascii_whitespace())
    {
        let mut key = [0u8; KEY_LEN];
        key.copy_from_slice(&bytes);
        return Ok(key);
    }
    let text = String::from_utf8(bytes).map_err(|_| {
        bad(format!(
            "neither {} hex digits nor {KEY_LEN} octets (AES-256)",
            2 * KEY_LEN
        ))
    })?;
    let hex = text.trim();
    if hex.len() != 2 * KEY_LEN || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(bad(format!(
            "the key must be {} hex digits (AES-256), found {} characters",
            2 * KEY_LEN,
            hex.len()
        )));
    }
    let mut key = [0u8; KEY_LEN];
    for (i, k) in key.iter_mut().enumerate() {
        *k = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).map_err(|e| bad(e.to_string()))?;
    }
    Ok(key)
}

/// What the ground's end of the space link did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SpaceLinkStats {
    /// FOP-1: frames sent, retransmitted, acknowledged, control commands, timeouts, alerts.
    pub fop: FopStats,
    /// TM frames the ground took.
    pub tm_frames: u32,
    /// TM frames the ground refused before SDLS (CRC, length, header).
    pub tm_bad_frame: u32,
    /// TM frames the ground refused for their MAC or SPI.
    pub tm_bad_auth: u32,
    /// TM frames refused as replays or beyond the window.
    pub tm_replayed: u32,
    /// Idle frames received (they carry the CLCW alone).
    pub idle_frames: u32,
    /// Telecommand packets dropped from a full backlog.
    pub backlog_dropped: u32,
    /// An outside ground's TC frames whose telecommand the ground read (for its record).
    pub outside_read: u32,
    /// An outside ground's TC frames the ground could not read: control commands, and frames
    /// damaged or under another key (they go up all the same: the robot judges them).
    pub outside_unread: u32,
}

/// An outside ground system (Yamcs) flying the link through the radio: its TC frames go up as
/// they are, and the ground station keeps a reader of them for its record.
struct Outside {
    /// A receiver of the uplink's association, to read the telecommands in the frames.
    reader: SecurityAssociation,
    /// TM frames received since the last [`SpaceLink::take_outside_frames`].
    frames: Vec<Vec<u8>>,
    buf: Vec<u8>,
}

/// The ground's end of the space link.
pub struct SpaceLink {
    fop: Fop<FOP_WINDOW>,
    tc_sa: SecurityAssociation,
    tm_sa: SecurityAssociation,
    backlog: VecDeque<Vec<u8>>,
    tapped: Option<Tapped>,
    stats: SpaceLinkStats,
    started: bool,
    buf: Vec<u8>,
    uplink: SaConfig,
    outside: Option<Outside>,
}

impl SpaceLink {
    /// The ground's end keyed with `key`; its TC frames' first anti-replay sequence number is
    /// `first_arsn` (so that a later run with the same key does not reuse an IV, give a number
    /// above any an earlier run used, e.g. from the clock).
    pub fn new(key: &[u8; KEY_LEN], first_arsn: u64) -> Self {
        let (up, down) = (uplink_sa(key), downlink_sa(key));
        Self {
            fop: Fop::new(FOP_WINDOW, FOP_T1, FOP_LIMIT),
            tc_sa: SecurityAssociation::new(&up, first_arsn, None),
            tm_sa: SecurityAssociation::new(&down, 1, None),
            backlog: VecDeque::new(),
            tapped: None,
            stats: SpaceLinkStats::default(),
            started: false,
            buf: vec![0; tc::FRAME_MAX],
            uplink: up,
            outside: None,
        }
    }

    /// Hands the link to an outside ground system from now on (`fsw-sim --ground ...
    /// --space-link frames`): its FOP-1 (Yamcs's COP-1) flies the uplink, so this end's FOP-1
    /// stays idle and its own telecommands are dropped and counted; every TM frame received is
    /// kept for the radio ([`SpaceLink::take_outside_frames`]) as well as read here.
    pub fn serve_outside(&mut self) {
        // A reader, not a gate: the robot judges every frame; a wide window keeps the record
        // whole after losses.
        let config = SaConfig {
            window: u64::MAX,
            ..self.uplink
        };
        self.outside.get_or_insert_with(|| Outside {
            reader: SecurityAssociation::new(&config, 1, None),
            frames: Vec::new(),
            buf: vec![0; tc::FRAME_MAX],
        });
    }

    /// Whether an outside ground system flies the link.
    pub fn is_outside(&self) -> bool {
        self.outside.is_some()
    }

    /// The TM frames received since the last call, for the outside ground system.
    pub fn take_outside_frames(&mut self) -> Vec<Vec<u8>> {
        self.outside
            .as_mut()
            .map(|o| std::mem::take(&mut o.frames))
            .unwrap_or_default()
    }

    /// The telecommand in an outside ground system's TC frame, for the ground's record (`None`:
    /// a control command, or a frame this end cannot read: damaged, replayed, another key).
    pub fn read_outside_tc(&mut self, now: f64, frame: &[u8]) -> Option<Vec<u8>> {
        let o = self.outside.as_mut()?;
        let buf = o.buf.get_mut(..frame.len())?;
        buf.copy_from_slice(frame);
        let packet = match tc::read_secured(buf, &mut o.reader) {
            Ok(f) if f.header.kind != tc::FrameType::Bc => buf.get(f.data.0..f.data.1),
            _ => None,
        }
        // A telecommand whose CRC holds (Yamcs 5.13.2 seals a COP-1 retransmission over the
        // first transmission's ciphertext: the MAC verifies, the plaintext is not the packet).
        .filter(|p| {
            p.len() >= 2 && {
                let (body, crc) = p.split_at(p.len() - 2);
                PACKET_CRC.checksum(body).to_be_bytes() == crc
            }
        });
        let Some(p) = packet else {
            self.stats.outside_unread += 1;
            return None;
        };
        self.stats.outside_read += 1;
        if let Some(tap) = &mut self.tapped {
            tap.sent.push((now, p.to_vec()));
        }
        Some(p.to_vec())
    }

    /// What it did so far.
    pub fn stats(&self) -> SpaceLinkStats {
        SpaceLinkStats {
            fop: self.fop.stats(),
            ..self.stats
        }
    }

    /// FOP-1's state.
    pub fn fop_state(&self) -> FopState {
        self.fop.state()
    }

    /// Keeps a copy of every packet the ground sends and receives from now on.
    pub fn tap(&mut self) {
        self.tapped.get_or_insert_with(Tapped::default);
    }

    /// The packets sent and received since the last call (empty unless tapped).
    pub fn take_tapped(&mut self) -> Tapped {
        self.tapped.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// The ground's end at `now`: starts COP-1 (Set V(R) 0) on the first call and again after
    /// an alert, feeds FOP-1 from the backlog, checks its timer, and puts every frame due on
    /// `up`.
    pub fn pump(&mut self, now: f64, up: &mut Channel) {
        if self.outside.is_some() {
            return;
        }
        if !self.started {
            self.started = true;
            self.fop.start_with_set_vr(now, 0);
        }
        self.fop.tick(now);
        if self.fop.state() == FopState::Initial {
            // After any alert: an Unlock clears a lockout and a wait alike, and FOP-1 goes on
            // from the V(R) the CLCW then reports.
            self.fop.start_with_unlock(now);
        }
        while self.fop.ready() {
            let Some(p) = self.backlog.pop_front() else {
                break;
            };
            // Packets longer than a frame never reach the backlog.
            let _ = self.fop.send(now, &p);
        }
        let (sa, buf) = (&mut self.tc_sa, &mut self.buf);
        self.fop.transmit(|t| {
            if let Ok(n) = tc::write_secured(t.kind, t.seq, t.data, sa, buf) {
                up.send(now, &buf[..n]);
            }
        });
    }

    /// A TM frame arrived at `now`; its CLCW goes to FOP-1, its packets are appended to `out`.
    pub fn on_ground(&mut self, now: f64, frame: &[u8], out: &mut Vec<Vec<u8>>) {
        if let Some(o) = &mut self.outside {
            o.frames.push(frame.to_vec());
        }
        let mut f = frame.to_vec();
        match tm::read_secured(&mut f, &mut self.tm_sa) {
            Ok(t) => {
                self.stats.tm_frames += 1;
                if t.header.vcid == tm::vc::IDLE {
                    self.stats.idle_frames += 1;
                }
                if let Some(c) = t.clcw.filter(|c| c.vcid == tc::TC_VCID) {
                    self.fop.clcw(now, &c);
                }
                for p in tm::packets(&f[t.data.0..t.data.1]) {
                    if let Some(tap) = &mut self.tapped {
                        tap.received.push((now, p.to_vec()));
                    }
                    out.push(p.to_vec());
                }
            }
            Err(TmError::Sdls(SdlsError::Replay | SdlsError::OutOfWindow)) => {
                self.stats.tm_replayed += 1
            }
            Err(TmError::Sdls(SdlsError::TooShort) | TmError::Frame(_)) => {
                self.stats.tm_bad_frame += 1
            }
            Err(TmError::Sdls(_)) => self.stats.tm_bad_auth += 1,
        }
    }
}

impl Uplink for SpaceLink {
    /// Queues a telecommand packet for FOP-1 (it goes up at the next [`SpaceLink::pump`]).
    fn send(&mut self, now: f64, packet: &[u8]) {
        if let Some(tap) = &mut self.tapped {
            tap.sent.push((now, packet.to_vec()));
        }
        if packet.len() > tc::DATA_MAX
            || self.backlog.len() >= BACKLOG_MAX
            || self.outside.is_some()
        {
            self.stats.backlog_dropped += 1;
            return;
        }
        self.backlog.push_back(packet.to_vec());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_files_must_be_private_and_64_hex_digits() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("freeflyer-sdls-key-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let write = |name: &str, text: &str, mode: u32| {
            let p = dir.join(name);
            std::fs::write(&p, text).unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).unwrap();
            p
        };
        let hex = "00112233445566778899aabbccddeeff00112233445566778899AABBCCDDEEFF";
        let good = write("good", &format!("{hex}\n"), 0o600);
        let key = read_key_file(&good).unwrap();
        assert_eq!((key[0], key[1], key[15], key[31]), (0x00, 0x11, 0xFF, 0xFF));
        let open = write("open", hex, 0o644);
        let e = read_key_file(&open).unwrap_err();
        assert!(e.contains("mode 644") && e.contains("chmod 600"), "{e}");
        let short = write("short", &hex[..62], 0o600);
        let e = read_key_file(&short).unwrap_err();
        assert!(e.contains("64 hex digits") && e.contains("short"), "{e}");
        let bad = write("bad", &hex.replace('a', "g"), 0o600);
        assert!(read_key_file(&bad).unwrap_err().contains("hex digits"));
        // Yamcs's form, the 32 octets.
        let raw: Vec<u8> = (0..32u8).map(|i| i.wrapping_mul(37) ^ 0xA5).collect();
        let rawp = dir.join("raw");
        std::fs::write(&rawp, &raw).unwrap();
        std::fs::set_permissions(&rawp, std::fs::Permissions::from_mode(0o600)).unwrap();
        assert_eq!(read_key_file(&rawp).unwrap().to_vec(), raw);
        std::fs::write(&rawp, [0xFFu8; 33]).unwrap();
        let e = read_key_file(&rawp).unwrap_err();
        assert!(e.contains("32 octets"), "{e}");
        let e = read_key_file(&dir.join("missing")).unwrap_err();
        assert!(e.contains("missing"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    use crate::ground::ChannelConfig;
    use fsw::protocol::frames::onboard::OnboardLink;
    use fsw::protocol::frames::tm::TM_FRAME_LEN;

    /// The robot's end as the flight computer runs it, for these tests of the ground's end.
    fn robot() -> OnboardLink {
        OnboardLink::new(&uplink_sa(&TEST_KEY), &downlink_sa(&TEST_KEY), 1)
    }

    /// One 10 ms step of both ends: the ground's frames up to `robot` (the telecommands it
    /// takes into `on_board`), `tm` and an idle frame when due down.
    fn step(
        t: f64,
        link: &mut SpaceLink,
        robot: &mut OnboardLink,
        (up, down): (&mut Channel, &mut Channel),
        tm: &[&[u8]],
        (on_board, on_ground): (&mut Vec<Vec<u8>>, &mut Vec<Vec<u8>>),
    ) {
        link.pump(t, up);
        while let Some(f) = up.receive(t) {
            on_board.extend(robot.receive(&f, true).map(<[u8]>::to_vec));
        }
        for p in tm {
            robot.take(p);
        }
        let mut out = [0u8; TM_FRAME_LEN];
        if down.is_free(t) && robot.next_frame((t * 1e9) as u64, &mut out).is_some() {
            down.send(t, &out);
        }
        while let Some(f) = down.receive(t) {
            link.on_ground(t, &f, on_ground);
        }
    }

    #[test]
    fn packets_cross_both_ways_in_frames_and_a_forged_frame_is_refused() {
        let mut link = SpaceLink::new(&TEST_KEY, 1);
        let mut robot = robot();
        let mut up = Channel::new(ChannelConfig::IDEAL, 1);
        let mut down = Channel::new(ChannelConfig::IDEAL, 2);
        let tc = fsw::pus::encode_tc(1, &fsw::cmd::Command::NoOp {});
        Uplink::send(&mut link, 0.0, &tc);
        let mut t = 0.0;
        let (mut on_board, mut on_ground) = (Vec::new(), Vec::new());
        let hk = [0x08, 0x65, 0xC0, 0, 0, 2, 0x20, 3, 25];
        let mut first = true;
        while t < 1.0 {
            let tm: &[&[u8]] = if first { &[&hk[..]] } else { &[] };
            first = false;
            step(
                t,
                &mut link,
                &mut robot,
                (&mut up, &mut down),
                tm,
                (&mut on_board, &mut on_ground),
            );
            t += 0.01;
        }
        // The Set V(R) first, then the telecommand, acknowledged by the CLCW.
        assert_eq!(on_board, vec![tc.to_vec()]);
        assert_eq!(on_ground.first().map(Vec::as_slice), Some(&hk[..]));
        let s = link.stats();
        assert_eq!((s.fop.control, s.fop.sent, s.fop.acknowledged), (1, 1, 1));
        assert_eq!(link.fop_state(), FopState::Active);
        assert!(s.idle_frames >= 1 && s.tm_frames > s.idle_frames, "{s:?}");
        // A frame under another key: refused and counted, nothing handed on.
        let mut forger = SecurityAssociation::new(&uplink_sa(&[9; KEY_LEN]), 100, None);
        let mut f = [0u8; tc::FRAME_MAX];
        let n = tc::write_secured(tc::FrameType::Ad, 1, &tc, &mut forger, &mut f).unwrap();
        assert_eq!(robot.receive(&f[..n], true), None);
        assert_eq!(robot.stats().bad_auth, 1);
    }

    #[test]
    fn the_ground_unlocks_a_locked_out_farm_and_goes_on() {
        let mut link = SpaceLink::new(&TEST_KEY, 1);
        let mut robot = robot();
        let mut up = Channel::new(ChannelConfig::IDEAL, 1);
        let mut down = Channel::new(ChannelConfig::IDEAL, 2);
        let tc = fsw::pus::encode_tc(1, &fsw::cmd::Command::NoOp {});
        let (mut on_board, mut on_ground) = (Vec::new(), Vec::new());
        let mut t = 0.0;
        let mut locked = false;
        while t < 5.0 {
            step(
                t,
                &mut link,
                &mut robot,
                (&mut up, &mut down),
                &[],
                (&mut on_board, &mut on_ground),
            );
            if !locked && link.fop_state() == FopState::Active {
                // A frame under the ground's own association (a second console, a ground
                // fault) numbered far outside FARM-1's window: lockout.
                let mut f = [0u8; tc::FRAME_MAX];
                let n = tc::write_secured(tc::FrameType::Ad, 128, b"x", &mut link.tc_sa, &mut f)
                    .unwrap();
                assert_eq!(robot.receive(&f[..n], true), None);
                assert_eq!(
                    robot.farm_state(),
                    fsw::protocol::frames::cop1::FarmState::Lockout
                );
                assert_eq!(robot.stats().lockouts, 1);
                locked = true;
                Uplink::send(&mut link, t, &tc);
            }
            t += 0.01;
        }
        let s = link.stats();
        assert!(locked);
        // The telecommand in flight when the lockout came is purged with the alert; the ground
        // station's own resend (not in this test) would send it again.
        assert_eq!(s.fop.alerts, 1, "{s:?}");
        assert_eq!(link.fop_state(), FopState::Active);
        assert_eq!(s.fop.control, 2, "Set V(R) at the start, then the Unlock");
        // After the Unlock the link carries telecommands again.
        Uplink::send(&mut link, t, &tc);
        for _ in 0..100 {
            step(
                t,
                &mut link,
                &mut robot,
                (&mut up, &mut down),
                &[],
                (&mut on_board, &mut on_ground),
            );
            t += 0.01;
        }
        assert_eq!(on_board.last(), Some(&tc.to_vec()));
        assert_eq!(robot.stats().lockouts, 1);
    }
}
