//! The robot's end of the space link: secured TC frames in through SDLS and FARM-1, the flight
//! software's telemetry packets out in secured TM frames with FARM-1's CLCW.
//!
//! What arrives is untrusted: a frame longer than the link's longest is dropped unread, and
//! every refusal is counted by its cause ([`OnboardStats`]) and changes nothing else: neither
//! FARM-1's V(R) nor the anti-replay sequence number moves for a frame that fails its CRC or
//! its MAC.

use super::cop1::{Clcw, Farm, FarmAction, FarmState};
use super::sdls::{SaConfig, SdlsError, SecurityAssociation};
use super::tc::{self, ControlCommand, FrameType, TcError};
use super::tm::{self, DataField, TM_FRAME_LEN, TmError, TmFramer};
use crate::protocol::pus::TM_MAX_LEN;

/// With nothing else going down, an idle frame carries the CLCW at least this often (ns), and
/// at once when it changes.
pub const CLCW_EVERY_NS: u64 = 500_000_000;
/// Telemetry packets the robot's end takes from the flight software in a tick at most: as many
/// as a frame's data field holds of the shortest.
pub const PACKETS_PER_TICK: u8 = 4;

/// The uplink's association (ground to robot), SPI 1, under `key`.
pub const fn uplink_sa(key: &[u8; super::sdls::KEY_LEN]) -> SaConfig {
    SaConfig {
        spi: 1,
        key: *key,
        iv_fixed: *b"TC\0\x01",
        window: 64,
    }
}

/// The downlink's association (robot to ground), SPI 2, under `key`.
pub const fn downlink_sa(key: &[u8; super::sdls::KEY_LEN]) -> SaConfig {
    SaConfig {
        spi: 2,
        key: *key,
        iv_fixed: *b"TM\0\x02",
        window: 1 << 16,
    }
}

/// What the robot's end of the link did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OnboardStats {
    /// TC frames received.
    pub tc_frames: u32,
    /// Telecommand packets handed to the flight software.
    pub accepted: u32,
    /// Control commands carried out (Unlock, Set V(R)).
    pub control: u32,
    /// Refused before SDLS: length, CRC, version, spacecraft, channel.
    pub bad_frame: u32,
    /// Refused by SDLS for the MAC or an unknown SPI: forged, or damaged with a good CRC.
    pub bad_auth: u32,
    /// Refused by SDLS as replays or beyond the anti-replay window.
    pub replayed: u32,
    /// Authentic, discarded by FARM-1 (out of sequence, lockout, no room).
    pub farm_discarded: u32,
    /// FARM-1's entries into lockout.
    pub lockouts: u32,
    /// TM frames sent (idle frames included).
    pub tm_frames: u32,
    /// Idle frames sent to carry the CLCW.
    pub idle_frames: u32,
}

/// The robot's end: FARM-1, the two security associations, the TM frame counters and the
/// frames being filled (housekeeping's and events', with at most one packet waiting for room).
#[derive(Clone, Debug)]
pub struct OnboardLink {
    farm: Farm,
    tc_sa: SecurityAssociation,
    tm_sa: SecurityAssociation,
    framer: TmFramer,
    stats: OnboardStats,
    rx: [u8; tc::FRAME_MAX],
    fields: [DataField; 2],
    held: [u8; TM_MAX_LEN],
    /// Octets of the packet in `held` (0: none waits).
    held_len: usize,
    /// When the last TM frame went (ns), and the CLCW it carried.
    last_tm: Option<u64>,
    last_clcw: Option<Clcw>,
}

impl OnboardLink {
    /// The link with `uplink` to check telecommands and `downlink` to secure telemetry, whose
    /// first anti-replay sequence number is `downlink_first_arsn` (kept from the last run on a
    /// real spacecraft, so that an IV never repeats under one key).
    pub fn new(uplink: &SaConfig, downlink: &SaConfig, downlink_first_arsn: u64) -> Self {
        Self {
            farm: Farm::new(tc::TC_VCID, super::cop1::FARM_WINDOW),
            tc_sa: SecurityAssociation::new(uplink, 1, None),
            tm_sa: SecurityAssociation::new(downlink, downlink_first_arsn, None),
            framer: TmFramer::new(),
            stats: OnboardStats::default(),
            rx: [0; tc::FRAME_MAX],
            fields: [DataField::new(), DataField::new()],
            held: [0; TM_MAX_LEN],
            held_len: 0,
            last_tm: None,
            last_clcw: None,
        }
    }

    /// What it did so far.
    pub const fn stats(&self) -> OnboardStats {
        self.stats
    }

    /// The anti-replay sequence number the next TM frame carries.
    pub const fn next_tm_arsn(&self) -> u64 {
        self.tm_sa.next_arsn()
    }

    /// FARM-1's report.
    pub const fn clcw(&self) -> Clcw {
        self.farm.clcw()
    }

    /// FARM-1's state.
    pub const fn farm_state(&self) -> FarmState {
        self.farm.state()
    }

    /// One received TC frame; `room` whether the flight software can take a telecommand now.
    /// The telecommand packet it carries when FARM-1 takes it.
    pub fn receive(&mut self, frame: &[u8], room: bool) -> Option<&[u8]> {
        self.stats.tc_frames = self.stats.tc_frames.saturating_add(1);
        if room {
            self.farm.buffer_released();
        }
        let Some(buf) = self.rx.get_mut(..frame.len()) else {
            self.stats.bad_frame = self.stats.bad_frame.saturating_add(1);
            return None;
        };
        buf.copy_from_slice(frame);
        if frame.len() <= tc::CLEAR_CONTROL_MAX {
            return self.receive_clear_control(frame);
        }
        let f = match tc::read_secured(buf, &mut self.tc_sa) {
            Ok(f) => f,
            Err(TcError::Frame(_)) | Err(TcError::Sdls(SdlsError::TooShort)) => {
                self.stats.bad_frame = self.stats.bad_frame.saturating_add(1);
                return None;
            }
            Err(TcError::Sdls(SdlsError::Replay | SdlsError::OutOfWindow)) => {
                self.stats.replayed = self.stats.replayed.saturating_add(1);
                return None;
            }
            Err(TcError::Sdls(_)) => {
                self.stats.bad_auth = self.stats.bad_auth.saturating_add(1);
                return None;
            }
        };
        let data = self.rx.get(f.data.0..f.data.1).unwrap_or(&[]);
        let locked = self.farm.state() == FarmState::Lockout;
        let action = match f.header.kind {
            FrameType::Ad => self.farm.frame_ad(f.header.seq, room),
            FrameType::Bd => self.farm.frame_bd(),
            FrameType::Bc => match ControlCommand::decode(data) {
                Ok(c) => self.farm.control(c),
                Err(_) => {
                    self.stats.bad_frame = self.stats.bad_frame.saturating_add(1);
                    return None;
                }
            },
        };
        if !locked && self.farm.state() == FarmState::Lockout {
            self.stats.lockouts = self.stats.lockouts.saturating_add(1);
        }
        match action {
            FarmAction::Accept => {
                self.stats.accepted = self.stats.accepted.saturating_add(1);
                Some(data)
            }
            FarmAction::Control => {
                self.stats.control = self.stats.control.saturating_add(1);
                None
            }
            FarmAction::Discard(_) => {
                self.stats.farm_discarded = self.stats.farm_discarded.saturating_add(1);
                None
            }
        }
    }

    /// A control command frame sent in the clear ([`tc::read_clear_control`]): carried out, or
    /// refused and counted as a bad frame.
    ///
    /// No control command enters lockout (Unlock leaves it, Set V(R) is refused in it), so
    /// none is counted here.
    fn receive_clear_control(&mut self, frame: &[u8]) -> Option<&[u8]> {
        match tc::read_clear_control(frame) {
            Ok(c) => match self.farm.control(c) {
                FarmAction::Discard(_) => {
                    self.stats.farm_discarded = self.stats.farm_discarded.saturating_add(1);
                }
                _ => self.stats.control = self.stats.control.saturating_add(1),
            },
            Err(_) => self.stats.bad_frame = self.stats.bad_frame.saturating_add(1),
        }
        None
    }

    /// The next TM frame of virtual channel `vcid` with `field` (`None`: an idle frame) and
    /// FARM-1's CLCW, secured, into `out`.
    pub fn send(
        &mut self,
        vcid: u8,
        field: Option<&mut DataField>,
        out: &mut [u8; TM_FRAME_LEN],
    ) -> Result<(), TmError> {
        let clcw = self.farm.clcw();
        self.framer.write(vcid, field, clcw, &mut self.tm_sa, out)?;
        self.stats.tm_frames = self.stats.tm_frames.saturating_add(1);
        Ok(())
    }
}

impl OnboardLink {
    /// Whether it takes another telemetry packet now (none waits for room).
    pub const fn wants_packet(&self) -> bool {
        self.held_len == 0
    }

    /// A telemetry packet into the frame being filled for its virtual channel; one that does
    /// not fit waits for the next frame of its channel, and until then [`Self::wants_packet`]
    /// is false. A packet longer than the flight software writes is not sent: `false`.
    pub fn take(&mut self, packet: &[u8]) -> bool {
        if packet.len() > TM_MAX_LEN || !self.wants_packet() {
            return false;
        }
        let vc = usize::from(vc_of(packet));
        if let Some(f) = self.fields.get_mut(vc)
            && f.push(packet)
        {
            return true;
        }
        if let Some(h) = self.held.get_mut(..packet.len()) {
            h.copy_from_slice(packet);
            self.held_len = packet.len();
        }
        true
    }

    /// The TM frame to send at `now` (ns) when the radio takes one: the events' frame if it
    /// holds anything, else the housekeeping's, else, no more often than [`CLCW_EVERY_NS`]
    /// unless the CLCW changed, an idle frame carrying the CLCW. Its virtual channel, or
    /// `None` when nothing is due.
    pub fn next_frame(&mut self, now: u64, out: &mut [u8; TM_FRAME_LEN]) -> Option<u8> {
        let vc = [tm::vc::EVENTS, tm::vc::HOUSEKEEPING]
            .into_iter()
            .find(|&v| {
                self.fields
                    .get(usize::from(v))
                    .is_some_and(|f| !f.is_empty())
            });
        let sent = match vc {
            Some(v) => {
                let mut field = self
                    .fields
                    .get_mut(usize::from(v))
                    .map(core::mem::take)
                    .unwrap_or_default();
                let sent = self.send(v, Some(&mut field), out).ok().map(|()| v);
                // Room again on this channel: the packet waiting goes in first.
                let (held, n) = (self.held, self.held_len);
                self.held_len = 0;
                if let Some(p) = held.get(..n).filter(|_| n > 0) {
                    self.take(p);
                }
                sent
            }
            None => {
                let clcw = self.farm.clcw();
                let due = match self.last_tm {
                    None => true,
                    Some(t) => now.saturating_sub(t) >= CLCW_EVERY_NS,
                };
                if self.last_clcw == Some(clcw) && !due {
                    return None;
                }
                let sent = self
                    .send(tm::vc::IDLE, None, out)
                    .ok()
                    .map(|()| tm::vc::IDLE);
                if sent.is_some() {
                    self.stats.idle_frames = self.stats.idle_frames.saturating_add(1);
                }
                sent
            }
        };
        if sent.is_some() {
            self.last_tm = Some(now);
            self.last_clcw = Some(self.farm.clcw());
        }
        sent
    }
}

/// The virtual channel a telemetry packet goes down on: housekeeping (service 3) on
/// [`tm::vc::HOUSEKEEPING`], everything else on [`tm::vc::EVENTS`].
pub fn vc_of(packet: &[u8]) -> u8 {
    match packet.get(7) {
        Some(&crate::protocol::pus::service::HOUSEKEEPING) => tm::vc::HOUSEKEEPING,
        _ => tm::vc::EVENTS,
    }
}
