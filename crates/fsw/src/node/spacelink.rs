//! The flight computer's end of the space link: the TC transfer frames the radio received (as
//! received, errors and all) go through SDLS and FARM-1 ([`OnboardLink`]) to dispatch, and the
//! flight software's telemetry packets go down in secured TM frames with FARM-1's CLCW, one
//! frame a tick when the radio takes one. Fixed capacity, no heap, no panic.
//!
//! A tick message whose flags say it carries frames (bit 1) is read this way; the reply then
//! carries TM frames instead of packets. Its refusal counts (damaged, unauthenticated,
//! replayed, discarded by FARM-1, lockouts) go into the housekeeping points
//! [`SPACE_LINK_POINTS`](crate::dict::tlm::SPACE_LINK_POINTS), whose structure is generated
//! from the run's first framed tick.
//!
//! The key reaches the flight computer as the laboratory link's does, out of band: a key file
//! of mode 600 or the key pipe ([`parse_space_key`]), never a message.
//!
//! Built with the crate's `space-link` feature; without it [`SpaceLinkEnd`] is a type with no
//! value, a flight computer cannot be keyed, and a tick carrying frames is refused (the
//! firmware's default image, which must hold no panic path).

use super::auth::{KeyError, key_from_hex};
use crate::base::hw::wire::Writer;
use crate::exec::FlightSoftware;
use crate::exec::gnc::ArlGnc;
use crate::protocol::frames::onboard::OnboardStats;
#[cfg(feature = "space-link")]
use crate::protocol::frames::onboard::{OnboardLink, PACKETS_PER_TICK, downlink_sa, uplink_sa};
pub use crate::protocol::frames::sdls::KEY_LEN;
#[cfg(feature = "space-link")]
use crate::protocol::frames::tm::TM_FRAME_LEN;
#[cfg(feature = "space-link")]
use crate::protocol::pus::TM_MAX_LEN;

/// The built-in key: public, for tests and development only. Any link that matters takes a key
/// file.
pub const TEST_KEY: [u8; KEY_LEN] = *b"freeflyer TEST key, not a secret";

/// TM frames one reply carries at most: the radio sends one a tick.
pub const MAX_TM_FRAMES: u8 = 1;

/// A space link key file's text: the AES-256 key as 64 hexadecimal digits, then, optionally
/// after white space, the downlink's first anti-replay sequence number as at most 16
/// hexadecimal digits (where the last run left it, so that an IV never repeats under the key).
pub fn parse_space_key(text: &[u8]) -> Result<([u8; KEY_LEN], Option<u64>), KeyError> {
    let mut words = text
        .split(|c| c.is_ascii_whitespace())
        .filter(|w| !w.is_empty());
    let key = key_from_hex(words.next().unwrap_or(&[]))?;
    let arsn = match words.next() {
        None => None,
        Some(w) if w.len() > 16 => return Err(KeyError::Length(2 * KEY_LEN + w.len())),
        Some(w) => {
            let mut v = 0u64;
            for (at, &c) in w.iter().enumerate() {
                let d = match c {
                    b'0'..=b'9' => c - b'0',
                    b'a'..=b'f' => c - b'a' + 10,
                    b'A'..=b'F' => c - b'A' + 10,
                    _ => return Err(KeyError::Digit(2 * KEY_LEN + 1 + at)),
                };
                v = (v << 4) | u64::from(d);
            }
            Some(v)
        }
    };
    if words.next().is_some() {
        return Err(KeyError::Length(2 * KEY_LEN + 17));
    }
    Ok((key, arsn))
}

/// The flight computer's end: the key, the robot's link end of the run, and the frame being
/// written.
#[derive(Clone, Debug)]
#[cfg(feature = "space-link")]
pub struct SpaceLinkEnd {
    key: [u8; KEY_LEN],
    link: OnboardLink,
    /// Whether the counts went to the flight software in this run yet.
    reported: bool,
    frame: [u8; TM_FRAME_LEN],
}

#[cfg(feature = "space-link")]
impl SpaceLinkEnd {
    /// The end keyed with `key`, its first TM frame numbered `first_arsn` (`None` only in a
    /// build without the `space-link` feature).
    pub fn keyed(key: &[u8; KEY_LEN], first_arsn: u64) -> Option<Self> {
        Some(Self::new(key, first_arsn))
    }

    /// The end keyed with `key`, its first TM frame numbered `first_arsn`.
    pub fn new(key: &[u8; KEY_LEN], first_arsn: u64) -> Self {
        Self {
            key: *key,
            link: OnboardLink::new(&uplink_sa(key), &downlink_sa(key), first_arsn.max(1)),
            reported: false,
            frame: [0; TM_FRAME_LEN],
        }
    }

    /// A new run: FARM-1 and the uplink's anti-replay state afresh (the ground starts COP-1
    /// with a Set V(R)), the downlink's sequence number going on from the last run's.
    pub fn restart(&mut self) {
        let next = self.link.next_tm_arsn();
        self.link = OnboardLink::new(&uplink_sa(&self.key), &downlink_sa(&self.key), next);
        self.reported = false;
    }

    /// What the link end did in this run.
    pub fn stats(&self) -> OnboardStats {
        self.link.stats()
    }

    /// The TC frames of a tick, in the order received: each telecommand FARM-1 takes goes to
    /// dispatch; then the counts to their housekeeping points.
    pub fn receive<'a>(
        &mut self,
        frames: impl Iterator<Item = &'a [u8]>,
        fsw: &mut FlightSoftware<ArlGnc>,
    ) {
        for f in frames {
            // Dispatch refuses what its queue cannot hold with a report of its own, so FARM-1
            // is never held back by it.
            if let Some(p) = self.link.receive(f, true) {
                fsw.uplink(p);
            }
        }
        let s = self.link.stats();
        fsw.space_link_counts(
            [
                s.tc_frames,
                s.accepted,
                s.bad_frame,
                s.bad_auth,
                s.replayed,
                s.farm_discarded,
                s.lockouts,
                s.tm_frames,
            ],
            !self.reported,
        );
        self.reported = true;
    }

    /// After the tick at `now` (ns): takes the flight software's telemetry packets into the
    /// frames being filled, and writes the TM frames the radio takes (`grant`, at most
    /// [`MAX_TM_FRAMES`]) to the reply, each a u16 length and its octets. How many it wrote.
    pub(crate) fn send(
        &mut self,
        fsw: &mut FlightSoftware<ArlGnc>,
        now: u64,
        grant: u8,
        w: &mut Writer<'_>,
    ) -> u8 {
        let mut packet = [0u8; TM_MAX_LEN];
        let mut taken = 0;
        while taken < PACKETS_PER_TICK && self.link.wants_packet() {
            let Some(p) = fsw.downlink(&mut packet).and_then(|n| packet.get(..n)) else {
                break;
            };
            self.link.take(p);
            taken += 1;
        }
        let mut sent = 0;
        while sent < grant.min(MAX_TM_FRAMES) {
            if self.link.next_frame(now, &mut self.frame).is_none() {
                break;
            }
            w.u16(TM_FRAME_LEN as u16);
            w.put(&self.frame);
            sent += 1;
        }
        sent
    }
}

/// Without the `space-link` feature: no end can be made, so every use of one is unreachable
/// and none of the space link's code is linked.
#[cfg(not(feature = "space-link"))]
#[derive(Clone, Debug)]
pub enum SpaceLinkEnd {}

// No value of the type exists, so no test of any build can run these bodies: a mutant of one
// changes nothing that can be observed.
#[cfg(not(feature = "space-link"))]
#[cfg_attr(test, mutants::skip)]
impl SpaceLinkEnd {
    /// `None`: this build has no space link.
    pub fn keyed(_key: &[u8; KEY_LEN], _first_arsn: u64) -> Option<Self> {
        None
    }

    /// Unreachable: there is no end.
    pub fn restart(&mut self) {
        match *self {}
    }

    /// Unreachable: there is no end.
    pub fn stats(&self) -> OnboardStats {
        match *self {}
    }

    /// Unreachable: there is no end.
    pub fn receive<'a>(
        &mut self,
        _frames: impl Iterator<Item = &'a [u8]>,
        _fsw: &mut FlightSoftware<ArlGnc>,
    ) {
        match *self {}
    }

    /// Unreachable: there is no end.
    pub(crate) fn send(
        &mut self,
        _fsw: &mut FlightSoftware<ArlGnc>,
        _now: u64,
        _grant: u8,
        _w: &mut Writer<'_>,
    ) -> u8 {
        match *self {}
    }
}
