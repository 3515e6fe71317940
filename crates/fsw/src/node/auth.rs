//! The laboratory link's authentication: a per-run key shared out of band, a session id, a
//! counter, and a MAC on every message.
//!
//! Every message ends in a trailer `[session u64][counter u32][tag 16 bytes]`, little-endian;
//! the tag is BLAKE2s keyed with the run's 32-byte key (RFC 7693 §2.5, `BLAKE2s-128`) over
//! everything before it, header and trailer fields included. BLAKE2s rather than HMAC-SHA-256
//! or CMAC-AES: its words are 32-bit (the M7's), the key is one compression per message rather
//! than HMAC's two extra ones, and it needs no table that AES would keep in flash.
//!
//! The session is chosen at each run's start: the plant side proposes one in the config
//! message's trailer; the flight side answers with the run's session, the proposal mixed with a
//! nonce of its own ([`Node::set_key`](super::Node::set_key)), so that a message recorded in
//! another run under the same key is refused. Counters: the plant side numbers its messages
//! 0 (config), 1, 2, …; the flight side answers each with the counter of the message it
//! answers.

use blake2::Blake2sMac;
use blake2::digest::consts::U16;
use blake2::digest::{KeyInit, Mac};

use super::{HEADER_LEN, MessageError};

/// Bytes of a link key.
pub const KEY_LEN: usize = 32;
/// Bytes of a MAC tag.
pub const TAG_LEN: usize = 16;
/// Bytes of the trailer after a message's body: session, counter, tag.
pub const TRAILER_LEN: usize = 8 + 4 + TAG_LEN;
/// Messages the flight side accepts to have been lost between two it received: a counter
/// further ahead than this is a jump, and refused.
pub const COUNTER_WINDOW: u32 = 16;

/// The session and counter a message's trailer carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Trailer {
    /// The run's session (the proposal, in a config message and its ready answer).
    pub session: u64,
    /// The plant side's message number (the number of the message answered, from the flight
    /// side).
    pub counter: u32,
}

/// Why a key could not be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyError {
    /// Not 64 hexadecimal digits (then, at most, white space): how many digits were read.
    Length(usize),
    /// A character that is not a hexadecimal digit, at this byte.
    Digit(usize),
}

impl core::fmt::Display for KeyError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            KeyError::Length(n) => write!(
                f,
                "a link key is {} hexadecimal digits, this one has {n}",
                2 * KEY_LEN
            ),
            KeyError::Digit(at) => write!(f, "byte {at} is not a hexadecimal digit"),
        }
    }
}

impl core::error::Error for KeyError {}

/// The bytes of a key written as 64 hexadecimal digits, optionally followed by white space (a
/// key file's text): the laboratory link's and the space link's keys alike.
pub fn key_from_hex(text: &[u8]) -> Result<[u8; KEY_LEN], KeyError> {
    let mut bytes = [0u8; KEY_LEN];
    let mut digits = 0usize;
    for (at, &c) in text.iter().enumerate() {
        let v = match c {
            b'0'..=b'9' => c - b'0',
            b'a'..=b'f' => c - b'a' + 10,
            b'A'..=b'F' => c - b'A' + 10,
            b' ' | b'\t' | b'\r' | b'\n' if digits == 2 * KEY_LEN => continue,
            _ if digits >= 2 * KEY_LEN => return Err(KeyError::Length(digits + 1)),
            _ => return Err(KeyError::Digit(at)),
        };
        if digits >= 2 * KEY_LEN {
            return Err(KeyError::Length(digits + 1));
        }
        let Some(b) = bytes.get_mut(digits / 2) else {
            return Err(KeyError::Length(digits));
        };
        *b = (*b << 4) | v;
        digits += 1;
    }
    if digits != 2 * KEY_LEN {
        return Err(KeyError::Length(digits));
    }
    Ok(bytes)
}

/// A run's link key, ready to tag and check messages.
#[derive(Clone)]
pub struct LinkKey {
    mac: Blake2sMac<U16>,
}

impl core::fmt::Debug for LinkKey {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        // Never the key itself.
        f.write_str("LinkKey(..)")
    }
}

impl LinkKey {
    /// The key of these bytes.
    pub fn new(bytes: &[u8; KEY_LEN]) -> Self {
        let mac = match Blake2sMac::<U16>::new_from_slice(bytes) {
            Ok(m) => m,
            // A 32-byte key is BLAKE2s's largest and always taken: unreachable, and a key of
            // all zero bytes rather than a panic if it were.
            Err(_) => Blake2sMac::<U16>::new(&Default::default()),
        };
        Self { mac }
    }

    /// A key written as 64 hexadecimal digits, optionally followed by white space (a key
    /// file's text).
    pub fn from_hex(text: &[u8]) -> Result<Self, KeyError> {
        key_from_hex(text).map(|b| Self::new(&b))
    }

    #[cfg(test)]
    fn tag(&self, covered: &[u8]) -> [u8; TAG_LEN] {
        let mut m = self.mac.clone();
        m.update(covered);
        m.finalize().into_bytes().into()
    }

    /// Writes `trailer` and the tag into the last [`TRAILER_LEN`] bytes of the message `msg`
    /// (its encoder left them for it). A message shorter than a trailer is left as it is.
    pub fn seal(&self, msg: &mut [u8], trailer: Trailer) {
        let Some(at) = msg.len().checked_sub(TRAILER_LEN) else {
            return;
        };
        let (head, tail) = msg.split_at_mut(at);
        let Some((fields, tag)) = tail.split_first_chunk_mut::<12>() else {
            return;
        };
        fields[..8].copy_from_slice(&trailer.session.to_le_bytes());
        fields[8..].copy_from_slice(&trailer.counter.to_le_bytes());
        let mut m = self.mac.clone();
        m.update(head);
        m.update(fields);
        let t: [u8; TAG_LEN] = m.finalize().into_bytes().into();
        if let Some(to) = tag.first_chunk_mut::<TAG_LEN>() {
            *to = t;
        }
    }

    /// The trailer of `msg` once its tag is checked (in constant time): `Auth` if it does not
    /// match, `Length` if the message cannot hold a header and a trailer.
    pub fn open(&self, msg: &[u8]) -> Result<Trailer, MessageError> {
        let short = MessageError::Length {
            declared: 0,
            got: msg.len(),
        };
        if msg.len() < HEADER_LEN + TRAILER_LEN {
            return Err(short);
        }
        let (covered, tag) = msg.split_at(msg.len() - TAG_LEN);
        let mut m = self.mac.clone();
        m.update(covered);
        m.verify_slice(tag).map_err(|_| MessageError::Auth)?;
        let fields = covered.get(covered.len() - 12..).ok_or(short)?;
        let (Some(session), Some(counter)) = (
            fields.first_chunk::<8>().copied(),
            fields.last_chunk::<4>().copied(),
        ) else {
            return Err(short);
        };
        Ok(Trailer {
            session: u64::from_le_bytes(session),
            counter: u32::from_le_bytes(counter),
        })
    }
}

/// Whether `counter` is the flight side's expected next one after `last`, allowing up to
/// [`COUNTER_WINDOW`] lost on the way: never the same or an older one, never a jump.
pub fn next_in_window(last: u32, counter: u32) -> bool {
    counter > last && counter - last <= COUNTER_WINDOW
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(b: u8) -> LinkKey {
        LinkKey::new(&[b; KEY_LEN])
    }

    /// RFC 7693 Appendix E's self-test gives keyed BLAKE2s's vectors in the BLAKE2 reference
    /// (`blake2s-kat.txt`): key 00..1f, empty input, 32-byte output begins 48a8997d; the crate's
    /// own tests carry it. This checks our truncation: the 16-byte tag is a parameter of the
    /// hash (its digest length), not the first half of the 32-byte one.
    #[test]
    fn the_tag_is_blake2s_128_keyed_and_not_a_truncated_blake2s_256() {
        let k: [u8; KEY_LEN] = core::array::from_fn(|i| i as u8);
        let t16 = LinkKey::new(&k).tag(b"");
        let mut m = Blake2sMac::<blake2::digest::consts::U32>::new_from_slice(&k).unwrap();
        m.update(b"");
        let t32: [u8; 32] = m.finalize().into_bytes().into();
        assert_eq!(
            &t32[..4],
            &[0x48, 0xa8, 0x99, 0x7d],
            "the RFC's keyed vector"
        );
        assert_ne!(&t16[..], &t32[..16]);
    }

    fn message(len: usize) -> [u8; 64] {
        let mut m = [0u8; 64];
        m[0] = b'T';
        m[1] = super::super::LINK_VERSION;
        m[2..4].copy_from_slice(&(len as u16).to_le_bytes());
        for (i, b) in m[HEADER_LEN..len - TRAILER_LEN].iter_mut().enumerate() {
            *b = i as u8;
        }
        m
    }

    #[test]
    fn a_sealed_message_opens_with_its_key_only_and_any_flipped_bit_is_refused() {
        let len = 50;
        let mut m = message(len);
        let t = Trailer {
            session: 0x0123_4567_89ab_cdef,
            counter: 7,
        };
        key(1).seal(&mut m[..len], t);
        assert_eq!(key(1).open(&m[..len]), Ok(t));
        assert_eq!(key(2).open(&m[..len]), Err(MessageError::Auth));
        for byte in 0..len {
            for bit in 0..8 {
                let mut f = m;
                f[byte] ^= 1 << bit;
                assert_eq!(
                    key(1).open(&f[..len]),
                    Err(MessageError::Auth),
                    "byte {byte} bit {bit}"
                );
            }
        }
        assert!(matches!(
            key(1).open(&m[..HEADER_LEN + TRAILER_LEN - 1]),
            Err(MessageError::Length { .. })
        ));
    }

    #[test]
    fn keys_are_read_from_64_hex_digits_and_nothing_else() {
        let hex = "00112233445566778899aabbccddeeff00112233445566778899AABBCCDDEEFF";
        let mut bytes = [0u8; KEY_LEN];
        for i in 0..KEY_LEN {
            bytes[i] = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap();
        }
        let a = LinkKey::from_hex(hex.as_bytes()).unwrap();
        let b = LinkKey::new(&bytes);
        assert_eq!(a.tag(b"x"), b.tag(b"x"));
        let nl = format!("{hex}\n");
        assert!(LinkKey::from_hex(nl.as_bytes()).is_ok());
        assert_eq!(
            LinkKey::from_hex(&hex.as_bytes()[..63]).unwrap_err(),
            KeyError::Length(63)
        );
        let long = format!("{hex}0");
        assert_eq!(
            LinkKey::from_hex(long.as_bytes()).unwrap_err(),
            KeyError::Length(65)
        );
        let bad = format!("{}g", &hex[..63]);
        assert_eq!(
            LinkKey::from_hex(bad.as_bytes()).unwrap_err(),
            KeyError::Digit(63)
        );
        assert_eq!(LinkKey::from_hex(b"").unwrap_err(), KeyError::Length(0));
        // The errors say what was wrong; a key's Debug never shows its bytes.
        assert_eq!(
            KeyError::Length(63).to_string(),
            "a link key is 64 hexadecimal digits, this one has 63"
        );
        assert_eq!(
            KeyError::Digit(7).to_string(),
            "byte 7 is not a hexadecimal digit"
        );
        assert_eq!(format!("{a:?}"), "LinkKey(..)");
    }

    /// White space ends a key file's key; it is not a separator inside it, and nothing but white
    /// space may follow the 64 digits.
    #[test]
    fn white_space_only_after_the_key() {
        let hex = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";
        for ws in [" ", "\t", "\r\n", "\n\n  "] {
            assert!(
                key_from_hex(format!("{hex}{ws}").as_bytes()).is_ok(),
                "{ws:?}"
            );
        }
        for (at, ws) in [(0, " "), (8, " "), (31, "\t"), (63, "\n")] {
            let split = format!("{}{ws}{}", &hex[..at], &hex[at..]);
            assert_eq!(
                key_from_hex(split.as_bytes()).unwrap_err(),
                KeyError::Digit(at),
                "{ws:?} at {at}"
            );
        }
        for tail in [" x", "\n0", "z", "\n\n1"] {
            assert_eq!(
                key_from_hex(format!("{hex}{tail}").as_bytes()).unwrap_err(),
                KeyError::Length(65),
                "{tail:?}"
            );
        }
        // Each digit's value lands in its nibble, most significant first.
        let k = key_from_hex(b"0123456789abcdefABCDEF0000000000000000000000000000000000000000fF")
            .unwrap();
        assert_eq!(
            &k[..11],
            &[
                0x01, 0x23, 0x45, 0x67, 0x89, 0xab, 0xcd, 0xef, 0xab, 0xcd, 0xef
            ]
        );
        assert_eq!(k[31], 0xff);
    }

    /// The trailer's wire form: session then counter, little-endian, then the tag over all before
    /// it; the shortest message (a header and a trailer) opens, a message too short for a
    /// trailer is left unsealed.
    #[test]
    fn the_trailer_is_laid_out_as_documented() {
        let len = HEADER_LEN + TRAILER_LEN;
        let mut m = message(len);
        let t = Trailer {
            session: 0x0102_0304_0506_0708,
            counter: 0x0a0b_0c0d,
        };
        key(3).seal(&mut m[..len], t);
        let f = &m[HEADER_LEN..len];
        assert_eq!(&f[..8], &t.session.to_le_bytes());
        assert_eq!(&f[8..12], &t.counter.to_le_bytes());
        assert_eq!(&f[12..], &key(3).tag(&m[..len - TAG_LEN]));
        assert_eq!(key(3).open(&m[..len]), Ok(t));
        let mut short = [0xA5u8; TRAILER_LEN - 1];
        key(3).seal(&mut short, t);
        assert_eq!(short, [0xA5u8; TRAILER_LEN - 1]);
    }

    #[test]
    fn the_counter_window_takes_the_next_few_and_refuses_repeats_and_jumps() {
        assert!(next_in_window(0, 1));
        assert!(next_in_window(5, 5 + COUNTER_WINDOW));
        assert!(!next_in_window(5, 6 + COUNTER_WINDOW));
        assert!(!next_in_window(5, 5));
        assert!(!next_in_window(5, 4));
        assert!(!next_in_window(5, u32::MAX));
        assert!(!next_in_window(u32::MAX, 0), "no wrap");
    }
}
