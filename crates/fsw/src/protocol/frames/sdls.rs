//! Space Data Link Security (CCSDS 355.0-B-2), authenticated encryption with AES-256-GCM.
//!
//! A [`SecurityAssociation`] (SA) is one direction's key, its security parameter index (SPI)
//! and its anti-replay state. The sender numbers its frames with the anti-replay sequence
//! number (ARSN), an 8-octet counter that forms the IV's last octets; the receiver takes a
//! frame only when its MAC verifies and its ARSN is ahead of the last one taken by at most the
//! association's window, so a replayed or reordered frame is refused, and so is a jump (which
//! would otherwise make every later genuine frame look old).
//!
//! Security header `SPI (2) | IV (12)`, trailer `MAC (16)`; the additional authenticated data
//! are every octet from the frame's start to the end of the security header.

use aes_gcm::aead::{AeadInOut, KeyInit};
use aes_gcm::{Aes256Gcm, Nonce, Tag};

/// Security parameter index field (octets).
pub const SPI_LEN: usize = 2;
/// Initialisation vector (octets): the GCM nonce.
pub const IV_LEN: usize = 12;
/// The IV's fixed field, set per association (octets).
pub const IV_FIXED_LEN: usize = 4;
/// Message authentication code: the full GCM tag (octets).
pub const MAC_LEN: usize = 16;
/// Security header (octets).
pub const HEADER_LEN: usize = SPI_LEN + IV_LEN;
/// What SDLS adds to a frame (octets).
pub const OVERHEAD: usize = HEADER_LEN + MAC_LEN;
/// AES-256 key (octets).
pub const KEY_LEN: usize = 32;

/// Why a secured frame was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SdlsError {
    /// The frame is too short for the security header and trailer.
    TooShort,
    /// The SPI names no association of this link.
    UnknownSpi(u16),
    /// The ARSN is not ahead of the last one taken (a replay or a reordered frame).
    Replay,
    /// The ARSN is further ahead than the window allows.
    OutOfWindow,
    /// The MAC does not verify: wrong key, or the frame was changed.
    BadMac,
    /// The sender's ARSN would wrap: the key must be changed.
    Exhausted,
}

impl SdlsError {
    /// The reason in words.
    pub const fn text(self) -> &'static str {
        match self {
            SdlsError::TooShort => "too short for the security header and trailer",
            SdlsError::UnknownSpi(_) => "unknown security parameter index",
            SdlsError::Replay => "anti-replay sequence number not ahead (replay)",
            SdlsError::OutOfWindow => "anti-replay sequence number beyond the window",
            SdlsError::BadMac => "authentication failed (MAC)",
            SdlsError::Exhausted => "anti-replay sequence number exhausted",
        }
    }
}

/// One direction's security association, as the configuration gives it.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct SaConfig {
    /// Security parameter index (1 to 0xFFFE; 0 and 0xFFFF are reserved).
    pub spi: u16,
    /// AES-256 key.
    pub key: [u8; KEY_LEN],
    /// The IV's fixed field: different for each direction that shares a key.
    pub iv_fixed: [u8; IV_FIXED_LEN],
    /// How far ahead of the last one taken an ARSN may be (frames).
    pub window: u64,
}

impl core::fmt::Debug for SaConfig {
    // The key never goes into a log.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SaConfig")
            .field("spi", &self.spi)
            .field("iv_fixed", &self.iv_fixed)
            .field("window", &self.window)
            .finish_non_exhaustive()
    }
}

/// A security association in use: the keyed cipher and the ARSN state of both ends (a link end
/// uses only one).
#[derive(Clone)]
pub struct SecurityAssociation {
    spi: u16,
    cipher: Aes256Gcm,
    iv_fixed: [u8; IV_FIXED_LEN],
    window: u64,
    /// Sender: the next ARSN.
    next: u64,
    /// Receiver: the last ARSN taken.
    last: Option<u64>,
    /// Receiver: frames refused (any [`SdlsError`]).
    refused: u32,
    /// Receiver: frames refused for their MAC.
    bad_mac: u32,
    /// Receiver: frames refused as replays or out of the window.
    replayed: u32,
}

impl core::fmt::Debug for SecurityAssociation {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SecurityAssociation")
            .field("spi", &self.spi)
            .field("next", &self.next)
            .field("last", &self.last)
            .finish_non_exhaustive()
    }
}

/// AES-256-GCM of `buf` in place with `iv` and `aad`: the tag.
pub fn seal(key: &[u8; KEY_LEN], iv: &[u8; IV_LEN], aad: &[u8], buf: &mut [u8]) -> [u8; MAC_LEN] {
    let cipher = Aes256Gcm::new(&(*key).into());
    seal_with(&cipher, iv, aad, buf)
}

fn seal_with(cipher: &Aes256Gcm, iv: &[u8; IV_LEN], aad: &[u8], buf: &mut [u8]) -> [u8; MAC_LEN] {
    let nonce = Nonce::from(*iv);
    // Fails only past GCM's length limits (2³⁶ octets), far above a frame.
    match cipher.encrypt_inout_detached(&nonce, aad, buf.into()) {
        Ok(tag) => tag.into(),
        Err(_) => [0; MAC_LEN],
    }
}

impl SecurityAssociation {
    /// An association from its configuration; the sender's first ARSN is `first_arsn` (at least
    /// 1), the receiver takes any first ARSN within the window of `expected_last` (the last one
    /// it knows was sent, `None` for a fresh association).
    pub fn new(config: &SaConfig, first_arsn: u64, expected_last: Option<u64>) -> Self {
        Self {
            spi: config.spi,
            cipher: Aes256Gcm::new(&config.key.into()),
            iv_fixed: config.iv_fixed,
            window: config.window.max(1),
            next: first_arsn.max(1),
            last: expected_last,
            refused: 0,
            bad_mac: 0,
            replayed: 0,
        }
    }

    /// Its SPI.
    pub const fn spi(&self) -> u16 {
        self.spi
    }

    /// The ARSN the next protected frame gets.
    pub const fn next_arsn(&self) -> u64 {
        self.next
    }

    /// The last ARSN taken by [`SecurityAssociation::unprotect`].
    pub const fn last_arsn(&self) -> Option<u64> {
        self.last
    }

    /// Frames refused so far.
    pub const fn refused(&self) -> u32 {
        self.refused
    }

    /// Frames refused for their MAC so far.
    pub const fn bad_mac(&self) -> u32 {
        self.bad_mac
    }

    /// Frames refused as replays or beyond the window so far.
    pub const fn replayed(&self) -> u32 {
        self.replayed
    }

    fn iv(&self, arsn: u64) -> [u8; IV_LEN] {
        let mut iv = [0u8; IV_LEN];
        iv[..IV_FIXED_LEN].copy_from_slice(&self.iv_fixed);
        iv[IV_FIXED_LEN..].copy_from_slice(&arsn.to_be_bytes());
        iv
    }

    /// Secures a frame in place. `frame[..at]` is the frame's header (final: it is
    /// authenticated), `frame[at + HEADER_LEN..at + HEADER_LEN + n]` the plaintext data field;
    /// writes the security header at `at`, encrypts the data field and writes the MAC after it.
    /// Returns the end of the trailer.
    pub fn protect(&mut self, frame: &mut [u8], at: usize, n: usize) -> Result<usize, SdlsError> {
        let end = at + OVERHEAD + n;
        if frame.len() < end {
            return Err(SdlsError::TooShort);
        }
        let arsn = self.next;
        self.next = arsn.checked_add(1).ok_or(SdlsError::Exhausted)?;
        let iv = self.iv(arsn);
        frame[at..at + SPI_LEN].copy_from_slice(&self.spi.to_be_bytes());
        frame[at + SPI_LEN..at + HEADER_LEN].copy_from_slice(&iv);
        let (aad, rest) = frame.split_at_mut(at + HEADER_LEN);
        let mac = seal_with(&self.cipher, &iv, aad, &mut rest[..n]);
        rest[n..n + MAC_LEN].copy_from_slice(&mac);
        Ok(end)
    }

    /// Checks and decrypts a secured data field in place: `frame[..at]` the frame's header,
    /// `frame[at..end]` the security header, the encrypted data and the MAC. Returns the
    /// plaintext's range in `frame`. A refusal is counted and leaves the anti-replay state as
    /// it was.
    pub fn unprotect(
        &mut self,
        frame: &mut [u8],
        at: usize,
        end: usize,
    ) -> Result<core::ops::Range<usize>, SdlsError> {
        let r = self.check(frame, at, end);
        match r {
            Err(SdlsError::BadMac) => {
                self.refused += 1;
                self.bad_mac += 1;
            }
            Err(SdlsError::Replay | SdlsError::OutOfWindow) => {
                self.refused += 1;
                self.replayed += 1;
            }
            Err(_) => self.refused += 1,
            Ok(_) => {}
        }
        r
    }

    fn check(
        &mut self,
        frame: &mut [u8],
        at: usize,
        end: usize,
    ) -> Result<core::ops::Range<usize>, SdlsError> {
        if end > frame.len() || end < at + OVERHEAD {
            return Err(SdlsError::TooShort);
        }
        let spi = u16::from_be_bytes([frame[at], frame[at + 1]]);
        if spi != self.spi {
            return Err(SdlsError::UnknownSpi(spi));
        }
        let mut iv = [0u8; IV_LEN];
        iv.copy_from_slice(&frame[at + SPI_LEN..at + HEADER_LEN]);
        let mut counter = [0u8; 8];
        counter.copy_from_slice(&iv[IV_FIXED_LEN..]);
        let arsn = u64::from_be_bytes(counter);
        let data = at + HEADER_LEN..end - MAC_LEN;
        let mut tag = [0u8; MAC_LEN];
        tag.copy_from_slice(&frame[data.end..end]);
        let (aad, rest) = frame.split_at_mut(data.start);
        let buf = rest.get_mut(..data.len()).ok_or(SdlsError::TooShort)?;
        // The MAC first: a forgery is counted as one whatever ARSN it claims; the state moves
        // only once both have passed.
        self.cipher
            .decrypt_inout_detached(&Nonce::from(iv), aad, buf.into(), &Tag::from(tag))
            .map_err(|_| SdlsError::BadMac)?;
        match self.last {
            Some(last) if arsn <= last => return Err(SdlsError::Replay),
            Some(last) if arsn - last > self.window => return Err(SdlsError::OutOfWindow),
            None if arsn == 0 => return Err(SdlsError::Replay),
            _ => {}
        }
        self.last = Some(arsn);
        Ok(data)
    }
}
