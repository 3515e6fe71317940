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
    /// TM frames sent (idle frames included).
    pub tm_frames: u32,
}

/// The robot's end: FARM-1, the two security associations and the TM frame counters.
#[derive(Clone, Debug)]
pub struct OnboardLink {
    farm: Farm,
    tc_sa: SecurityAssociation,
    tm_sa: SecurityAssociation,
    framer: TmFramer,
    stats: OnboardStats,
    rx: [u8; tc::FRAME_MAX],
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
        }
    }

    /// What it did so far.
    pub const fn stats(&self) -> OnboardStats {
        self.stats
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
        let data = &self.rx[f.data.0..f.data.1];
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

/// The virtual channel a telemetry packet goes down on: housekeeping (service 3) on
/// [`tm::vc::HOUSEKEEPING`], everything else on [`tm::vc::EVENTS`].
pub fn vc_of(packet: &[u8]) -> u8 {
    match packet.get(7) {
        Some(&crate::protocol::pus::service::HOUSEKEEPING) => tm::vc::HOUSEKEEPING,
        _ => tm::vc::EVENTS,
    }
}
