//! The space link as flight systems build it, between the ground station and the robot: the
//! telecommand packets go up in secured TC transfer frames under COP-1, the telemetry packets
//! come down in secured TM transfer frames with FARM-1's CLCW ([`fsw::protocol::frames`]).
//!
//! The ground's end is FOP-1 and its two security associations; the robot's end is
//! [`OnboardLink`] (SDLS, FARM-1, the TM frame counters), the flight-side code, run here at the
//! robot's radio, between the link model and the flight software's uplink and downlink. The link
//! model ([`crate::ground::Channel`]) then acts on frames: a lost frame is a gap FARM-1 sees
//! and COP-1 fills, a flipped bit fails the frame's CRC (or, where the CRC misses it, its MAC).
//!
//! Keys: one AES-256 key for both directions, each with its own SPI and IV fixed field, from a
//! key file (`fsw-sim --sdls-key-file`: 64 hex digits, mode 0600) or else the built-in
//! [`TEST_KEY`], which is public and named so.
//!
//! The ground restarts COP-1 by itself after an alert (lockout, transmission limit) with an
//! Unlock, going on from the V(R) the CLCW reports: the frames purged are the ones the ground station's own resends
//! (PUS level, [`crate::ground::GroundStation::resend_due`]) recover.

use std::collections::VecDeque;

use fsw::protocol::frames::cop1::{Clcw, Fop, FopState, FopStats};
use fsw::protocol::frames::onboard::{OnboardLink, OnboardStats, vc_of};
use fsw::protocol::frames::sdls::{KEY_LEN, SaConfig, SdlsError, SecurityAssociation};
use fsw::protocol::frames::tc;
use fsw::protocol::frames::tm::{self, DataField, TM_FRAME_LEN, TmError};

use crate::ground::{Channel, Tapped, Uplink};

/// The built-in key: public, for tests and development only. Any link that matters takes a key
/// file.
pub const TEST_KEY: [u8; KEY_LEN] = *b"freeflyer TEST key, not a secret";
/// Frames FOP-1 keeps unacknowledged at most (below FARM-1's positive window half).
pub const FOP_WINDOW: usize = 8;
/// FOP-1's timer T1 (s): above the round trip of the slowest shipped link.
pub const FOP_T1: f64 = 1.0;
/// FOP-1's transmission limit (transmissions of a frame, the first included).
pub const FOP_LIMIT: u32 = 8;
/// With nothing else going down, an idle frame carries the CLCW at least this often (s), and at
/// once when it changes.
pub const CLCW_EVERY: f64 = 0.5;
/// Telemetry packets the radio takes from the flight software in a tick when the downlink is
/// free: as many as a frame's data field holds of the shortest.
pub const PACKETS_PER_FRAME: u8 = 4;
/// Telecommand packets waiting for FOP-1's window at most; more are dropped and counted.
pub const BACKLOG_MAX: usize = 256;

/// The uplink's association (ground to robot).
pub fn uplink_sa(key: &[u8; KEY_LEN]) -> SaConfig {
    SaConfig {
        spi: 1,
        key: *key,
        iv_fixed: *b"TC\0\x01",
        window: 64,
    }
}

/// The downlink's association (robot to ground).
pub fn downlink_sa(key: &[u8; KEY_LEN]) -> SaConfig {
    SaConfig {
        spi: 2,
        key: *key,
        iv_fixed: *b"TM\0\x02",
        window: 1 << 16,
    }
}

/// Reads a key file: 64 hex digits (whitespace around them allowed), readable by its owner only.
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
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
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

/// What the space link did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SpaceLinkStats {
    /// FOP-1: frames sent, retransmitted, acknowledged, control commands, timeouts, alerts.
    pub fop: FopStats,
    /// The robot's end: frames in, refused by cause, TM frames out.
    pub onboard: OnboardStats,
    /// TM frames the ground took.
    pub tm_frames: u32,
    /// TM frames the ground refused before SDLS (CRC, length, header).
    pub tm_bad_frame: u32,
    /// TM frames the ground refused for their MAC or SPI.
    pub tm_bad_auth: u32,
    /// TM frames refused as replays or beyond the window.
    pub tm_replayed: u32,
    /// Idle frames sent to carry the CLCW.
    pub idle_frames: u32,
    /// Telecommand packets dropped from a full backlog.
    pub backlog_dropped: u32,
}

/// Both ends of the space link.
pub struct SpaceLink {
    fop: Fop<FOP_WINDOW>,
    tc_sa: SecurityAssociation,
    tm_sa: SecurityAssociation,
    onboard: OnboardLink,
    backlog: VecDeque<Vec<u8>>,
    /// The frames being filled: housekeeping's and events'.
    fields: [DataField; 2],
    /// Telemetry packets taken from the flight software, not yet in a frame.
    pending: VecDeque<Vec<u8>>,
    last_tm: f64,
    last_clcw: Option<Clcw>,
    tapped: Option<Tapped>,
    stats: SpaceLinkStats,
    started: bool,
    buf: Vec<u8>,
}

impl SpaceLink {
    /// Both ends keyed with `key`; the senders' first anti-replay sequence number is
    /// `first_arsn` (so that a later run with the same key does not reuse an IV, give a number
    /// above any an earlier run used, e.g. from the clock).
    pub fn new(key: &[u8; KEY_LEN], first_arsn: u64) -> Self {
        let (up, down) = (uplink_sa(key), downlink_sa(key));
        Self {
            fop: Fop::new(FOP_WINDOW, FOP_T1, FOP_LIMIT),
            tc_sa: SecurityAssociation::new(&up, first_arsn, None),
            tm_sa: SecurityAssociation::new(&down, 1, None),
            onboard: OnboardLink::new(&up, &down, first_arsn),
            backlog: VecDeque::new(),
            fields: [DataField::new(), DataField::new()],
            pending: VecDeque::new(),
            last_tm: f64::NEG_INFINITY,
            last_clcw: None,
            tapped: None,
            stats: SpaceLinkStats::default(),
            started: false,
            buf: vec![0; tc::FRAME_MAX],
        }
    }

    /// What it did so far.
    pub fn stats(&self) -> SpaceLinkStats {
        SpaceLinkStats {
            fop: self.fop.stats(),
            onboard: self.onboard.stats(),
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

    /// The robot's end: a TC frame arrived; the telecommand it carries, if FARM-1 takes it.
    pub fn on_board(&mut self, frame: &[u8]) -> Option<Vec<u8>> {
        self.onboard.receive(frame, true).map(<[u8]>::to_vec)
    }

    /// How many telemetry packets the radio takes from the flight software this tick: none
    /// while packets that did not fit a frame wait, else a frame's worth.
    pub fn grant(&self) -> u8 {
        if self.pending.is_empty() {
            PACKETS_PER_FRAME
        } else {
            0
        }
    }

    /// The robot's end: the flight software's telemetry packets of this tick into the frame
    /// being filled for their virtual channel (a packet that does not fit waits for the next);
    /// when `down` is free, the events' frame goes if it holds anything, else the
    /// housekeeping's, else (no more often than [`CLCW_EVERY`] unless the CLCW changed) an idle
    /// frame carrying the CLCW.
    pub fn downlink<'a>(
        &mut self,
        now: f64,
        packets: impl IntoIterator<Item = &'a [u8]>,
        down: &mut Channel,
    ) {
        for p in packets {
            // The flight software's packets are never longer; anything else is not sent.
            if p.len() <= fsw::pus::TM_MAX_LEN {
                self.pending.push_back(p.to_vec());
            }
        }
        self.fill();
        if !down.is_free(now) {
            return;
        }
        let mut out = [0u8; TM_FRAME_LEN];
        let vc = [tm::vc::EVENTS, tm::vc::HOUSEKEEPING]
            .into_iter()
            .find(|&v| !self.fields[usize::from(v)].is_empty());
        match vc {
            Some(v) => {
                let mut field = std::mem::take(&mut self.fields[usize::from(v)]);
                self.send_tm(now, v, Some(&mut field), &mut out, down);
                self.fill();
            }
            None => {
                let clcw = self.onboard.clcw();
                if self.last_clcw != Some(clcw) || now - self.last_tm >= CLCW_EVERY {
                    self.send_tm(now, tm::vc::IDLE, None, &mut out, down);
                    self.stats.idle_frames += 1;
                }
            }
        }
    }

    /// Moves waiting packets into their channel's field while they fit, in order.
    fn fill(&mut self) {
        while let Some(p) = self.pending.front() {
            let f = &mut self.fields[usize::from(vc_of(p))];
            if !f.push(p) {
                break;
            }
            self.pending.pop_front();
        }
    }

    fn send_tm(
        &mut self,
        now: f64,
        vc: u8,
        field: Option<&mut DataField>,
        out: &mut [u8; TM_FRAME_LEN],
        down: &mut Channel,
    ) {
        if self.onboard.send(vc, field, out).is_ok() {
            down.send(now, out);
            self.last_tm = now;
            self.last_clcw = Some(self.onboard.clcw());
        }
    }

    /// The ground's end: a TM frame arrived at `now`; its CLCW goes to FOP-1, its packets are
    /// appended to `out`.
    pub fn on_ground(&mut self, now: f64, frame: &[u8], out: &mut Vec<Vec<u8>>) {
        let mut f = frame.to_vec();
        match tm::read_secured(&mut f, &mut self.tm_sa) {
            Ok(t) => {
                self.stats.tm_frames += 1;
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
        if packet.len() > tc::DATA_MAX || self.backlog.len() >= BACKLOG_MAX {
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
        let e = read_key_file(&dir.join("missing")).unwrap_err();
        assert!(e.contains("missing"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn packets_cross_both_ways_in_frames_and_a_forged_frame_is_refused() {
        use crate::ground::ChannelConfig;
        let mut link = SpaceLink::new(&TEST_KEY, 1);
        let mut up = Channel::new(ChannelConfig::IDEAL, 1);
        let mut down = Channel::new(ChannelConfig::IDEAL, 2);
        let tc = fsw::pus::encode_tc(1, &fsw::cmd::Command::NoOp {});
        Uplink::send(&mut link, 0.0, &tc);
        let mut t = 0.0;
        let mut on_board = Vec::new();
        let mut on_ground = Vec::new();
        let hk = [0x08, 0x65, 0xC0, 0, 0, 2, 0x20, 3, 25];
        while t < 1.0 {
            link.pump(t, &mut up);
            while let Some(f) = up.receive(t) {
                on_board.extend(link.on_board(&f));
            }
            link.downlink(t, [&hk[..]], &mut down);
            while let Some(f) = down.receive(t) {
                link.on_ground(t, &f, &mut on_ground);
            }
            t += 0.01;
        }
        // The Set V(R) first, then the telecommand, acknowledged by the CLCW.
        assert_eq!(on_board, vec![tc.to_vec()]);
        assert_eq!(on_ground.first().map(Vec::as_slice), Some(&hk[..]));
        let s = link.stats();
        assert_eq!((s.fop.control, s.fop.sent, s.fop.acknowledged), (1, 1, 1));
        assert_eq!(link.fop_state(), FopState::Active);
        // A frame under another key: refused and counted, nothing handed on.
        let mut forger = SecurityAssociation::new(&uplink_sa(&[9; KEY_LEN]), 100, None);
        let mut f = [0u8; tc::FRAME_MAX];
        let n = tc::write_secured(tc::FrameType::Ad, 1, &tc, &mut forger, &mut f).unwrap();
        assert_eq!(link.on_board(&f[..n]), None);
        assert_eq!(link.stats().onboard.bad_auth, 1);
    }

    #[test]
    fn the_ground_unlocks_a_locked_out_farm_and_goes_on() {
        use crate::ground::ChannelConfig;
        let mut link = SpaceLink::new(&TEST_KEY, 1);
        let mut up = Channel::new(ChannelConfig::IDEAL, 1);
        let mut down = Channel::new(ChannelConfig::IDEAL, 2);
        let tc = fsw::pus::encode_tc(1, &fsw::cmd::Command::NoOp {});
        let (mut on_board, mut on_ground) = (Vec::new(), Vec::new());
        let mut t = 0.0;
        let mut locked = false;
        while t < 5.0 {
            link.pump(t, &mut up);
            while let Some(fr) = up.receive(t) {
                on_board.extend(link.on_board(&fr));
            }
            if !locked && link.fop_state() == FopState::Active {
                // A frame under the ground's own association (a second console, a ground
                // fault) numbered far outside FARM-1's window: lockout.
                let mut f = [0u8; tc::FRAME_MAX];
                let n = tc::write_secured(tc::FrameType::Ad, 128, b"x", &mut link.tc_sa, &mut f)
                    .unwrap();
                assert_eq!(link.on_board(&f[..n]), None);
                assert_eq!(
                    link.onboard.farm_state(),
                    fsw::protocol::frames::cop1::FarmState::Lockout
                );
                locked = true;
                Uplink::send(&mut link, t, &tc);
            }
            link.downlink(t, [], &mut down);
            while let Some(fr) = down.receive(t) {
                link.on_ground(t, &fr, &mut on_ground);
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
            link.pump(t, &mut up);
            while let Some(fr) = up.receive(t) {
                on_board.extend(link.on_board(&fr));
            }
            link.downlink(t, [], &mut down);
            while let Some(fr) = down.receive(t) {
                link.on_ground(t, &fr, &mut on_ground);
            }
            t += 0.01;
        }
        assert_eq!(on_board.last(), Some(&tc.to_vec()));
    }
}
