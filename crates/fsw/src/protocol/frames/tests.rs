use super::cop1::{
    Alert, Clcw, Discard, Farm, FarmAction, FarmState, Fop, FopError, FopState, Transmit,
};
use super::sdls::{self, SaConfig, SdlsError, SecurityAssociation};
use super::tc::{self, ControlCommand, FrameType, TcError, TcHeader};
use super::tm::{self, DataField, TmError, TmFramer, TmHeader};
use super::{FECF, FrameError, SPACECRAFT_ID};
use crate::cmd::Command;
use crate::modes::Mode;

/// A clearly named test key: never a mission's.
const TEST_KEY: [u8; 32] = *b"freeflyer TEST key, not a secret";

fn sa_config(spi: u16) -> SaConfig {
    SaConfig {
        spi,
        key: TEST_KEY,
        iv_fixed: [0, 0, 0, spi as u8],
        window: 16,
    }
}

fn pair(spi: u16) -> (SecurityAssociation, SecurityAssociation) {
    let c = sa_config(spi);
    (
        SecurityAssociation::new(&c, 1, None),
        SecurityAssociation::new(&c, 1, None),
    )
}

fn hex(s: &str) -> std::vec::Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

#[test]
fn fecf_is_crc16_ccitt_false() {
    // The catalogue's check value of CRC-16/IBM-3740 (CCITT-FALSE), the code of 232.0-B-4 §4.1.4.2.
    assert_eq!(FECF.checksum(b"123456789"), 0x29B1);
}

#[test]
fn tc_primary_header_bits_are_the_standards() {
    let h = TcHeader {
        kind: FrameType::Bc,
        scid: 0x2AB,
        vcid: 0x15,
        len: 0x1A6,
        seq: 0x7E,
    };
    // 00 1 1 00 1010101011 | 010101 0110100101 | 01111110
    assert_eq!(h.encode(), [0x32, 0xAB, 0x55, 0xA5, 0x7E]);
    assert_eq!(TcHeader::decode(&h.encode()), Ok(h));
    let ad = TcHeader {
        kind: FrameType::Ad,
        ..h
    };
    assert_eq!(ad.encode()[0], 0x02);
    let bd = TcHeader {
        kind: FrameType::Bd,
        ..h
    };
    assert_eq!(bd.encode()[0], 0x22);
    // Control command flag without bypass: no such frame type.
    assert_eq!(
        TcHeader::decode(&[0x12, 0xAB, 0x55, 0xA5, 0x7E]),
        Err(FrameError::BadControl)
    );
    for v in [0x40, 0x80, 0xC0] {
        assert_eq!(
            TcHeader::decode(&[0x02 | v, 0xAB, 0x55, 0xA5, 0x7E]),
            Err(FrameError::BadVersion)
        );
    }
    assert_eq!(TcHeader::decode(&[0; 4]), Err(FrameError::TooShort));
    // The largest frame: length field 1023.
    let max = TcHeader { len: 1024, ..h };
    assert_eq!(&max.encode()[2..4], &[0x57, 0xFF]);
}

#[test]
fn control_commands_are_the_standards_octets() {
    assert_eq!(ControlCommand::Unlock.encode(), ([0, 0, 0], 1));
    assert_eq!(
        ControlCommand::SetVr(0x9C).encode(),
        ([0x82, 0x00, 0x9C], 3)
    );
    assert_eq!(ControlCommand::decode(&[0]), Ok(ControlCommand::Unlock));
    assert_eq!(
        ControlCommand::decode(&[0x82, 0, 7]),
        Ok(ControlCommand::SetVr(7))
    );
    for bad in [
        &[][..],
        &[1],
        &[0x82, 0],
        &[0x82, 1, 7],
        &[0x83, 0, 7],
        &[0, 0],
    ] {
        assert_eq!(ControlCommand::decode(bad), Err(FrameError::BadControl));
    }
}

#[test]
fn tm_primary_header_bits_are_the_standards() {
    let h = TmHeader {
        scid: 0x2AB,
        vcid: 5,
        ocf: true,
        mcfc: 0x12,
        vcfc: 0x34,
        fhp: 0x7FE,
    };
    // 00 1010101011 101 1 | mcfc | vcfc | 0 0 0 11 11111111110
    assert_eq!(h.encode(), [0x2A, 0xBB, 0x12, 0x34, 0x1F, 0xFE]);
    assert_eq!(TmHeader::decode(&h.encode()), Ok(h));
    let z = TmHeader {
        scid: 1,
        vcid: 0,
        ocf: false,
        mcfc: 0,
        vcfc: 0,
        fhp: 0,
    };
    assert_eq!(z.encode(), [0x00, 0x10, 0, 0, 0x18, 0x00]);
    assert_eq!(
        TmHeader::decode(&[0x40, 0x10, 0, 0, 0x18, 0]),
        Err(FrameError::BadVersion)
    );
}

#[test]
fn clcw_bits_are_the_standards() {
    let c = Clcw {
        status: 5,
        vcid: 0x2A,
        no_rf: true,
        no_bit_lock: false,
        lockout: true,
        wait: false,
        retransmit: true,
        farm_b: 2,
        report: 0xC3,
    };
    // 0 00 101 01 | 101010 00 | 1 0 1 0 1 10 0 | 11000011
    assert_eq!(c.encode(), [0x15, 0xA8, 0xAC, 0xC3]);
    assert_eq!(Clcw::decode(c.encode()), Some(c));
    // One flag at a time lands on its own bit.
    let one = |f: fn(&mut Clcw)| {
        let mut c = Clcw::default();
        f(&mut c);
        u32::from_be_bytes(c.encode()) & !0x0100_0000
    };
    assert_eq!(one(|c| c.no_rf = true), 1 << 15);
    assert_eq!(one(|c| c.no_bit_lock = true), 1 << 14);
    assert_eq!(one(|c| c.lockout = true), 1 << 13);
    assert_eq!(one(|c| c.wait = true), 1 << 12);
    assert_eq!(one(|c| c.retransmit = true), 1 << 11);
    assert_eq!(one(|c| c.farm_b = 1), 1 << 9);
    // A value wider than its field is cut to it, and touches no other field.
    let wide = Clcw {
        status: 0xFF,
        vcid: 0xFF,
        farm_b: 0xFF,
        ..Clcw::default()
    };
    assert_eq!(
        u32::from_be_bytes(wide.encode()),
        (7 << 26) | (1 << 24) | (0x3F << 18) | (3 << 9)
    );
    // Not a CLCW: the type bit set, another version, another COP.
    assert_eq!(Clcw::decode([0x81, 0, 0, 0]), None);
    assert_eq!(Clcw::decode([0x21, 0, 0, 0]), None);
    assert_eq!(Clcw::decode([0x41, 0, 0, 0]), None);
    assert_eq!(Clcw::decode([0x02, 0, 0, 0]), None);
    assert_eq!(Clcw::decode([0x00, 0, 0, 0]), None);
}

#[test]
fn aes_gcm_matches_a_nist_vector() {
    // NIST CAVP gcmEncryptExtIV256.rsp, a case with plaintext and AAD.
    let key: [u8; 32] = hex("92e11dcdaa866f5ce790fd24501f92509aacf4cb8b1339d50c9c1240935dd08b")
        .try_into()
        .unwrap();
    let iv: [u8; 12] = hex("ac93a1a6145299bde902f21a").try_into().unwrap();
    let mut buf = hex("2d71bcfa914e4ac045b2aa60955fad24");
    let tag = sdls::seal(
        &key,
        &iv,
        &hex("1e0889016f67601c8ebea4943bc23ad6"),
        &mut buf,
    );
    assert_eq!(buf, hex("8995ae2e6df3dbf96fac7b7137bae67f"));
    assert_eq!(tag.to_vec(), hex("eca5aa77d51d4a0a14d9c51e1da474ab"));
}

#[test]
fn sdls_layout_is_spi_iv_then_mac() {
    let (mut tx, _) = pair(0x0102);
    let mut f = [0u8; 5 + sdls::OVERHEAD + 4];
    f[..5].copy_from_slice(b"HEADR");
    f[5 + sdls::HEADER_LEN..][..4].copy_from_slice(b"data");
    let end = tx.protect(&mut f, 5, 4).unwrap();
    assert_eq!(end, f.len());
    assert_eq!(&f[5..7], &[0x01, 0x02]);
    // IV: the fixed field, then the ARSN 1 in eight octets.
    assert_eq!(&f[7..19], &[0, 0, 0, 2, 0, 0, 0, 0, 0, 0, 0, 1]);
    assert_ne!(&f[19..23], b"data");
    // The MAC is GCM's tag over the header and security header.
    let mut again = *b"data";
    let iv: [u8; 12] = f[7..19].try_into().unwrap();
    let tag = sdls::seal(&TEST_KEY, &iv, &f[..19], &mut again);
    assert_eq!(&f[19..23], &again);
    assert_eq!(&f[23..], &tag);
    assert_eq!(tx.next_arsn(), 2);
}

/// A TC transfer frame of `kind` numbered `seq`, carrying `data`, secured with `sa`.
pub(crate) fn tc_frame(
    sa: &mut SecurityAssociation,
    kind: FrameType,
    seq: u8,
    data: &[u8],
) -> Vec<u8> {
    let mut out = [0u8; tc::FRAME_MAX];
    let n = tc::write_secured(kind, seq, data, sa, &mut out).unwrap();
    out[..n].to_vec()
}

#[test]
fn tc_frames_round_trip_and_every_bit_flip_is_refused() {
    let (mut tx, mut rx) = pair(1);
    let packet = crate::pus::encode_tc(7, &Command::SetMode { mode: Mode::Idle });
    let frame = tc_frame(&mut tx, FrameType::Ad, 9, &packet);
    assert_eq!(frame.len(), 5 + 30 + packet.len() + 2);
    let h = TcHeader::decode(&frame).unwrap();
    assert_eq!(
        (h.kind, h.scid, h.vcid, usize::from(h.len), h.seq),
        (FrameType::Ad, SPACECRAFT_ID, tc::TC_VCID, frame.len(), 9)
    );
    for at in 0..frame.len() * 8 {
        let mut bad = frame.clone();
        bad[at / 8] ^= 0x80 >> (at % 8);
        let e = tc::read_secured(&mut bad, &mut rx).unwrap_err();
        assert!(
            matches!(
                e,
                TcError::Frame(_) | TcError::Sdls(SdlsError::BadMac | SdlsError::UnknownSpi(_))
            ),
            "bit {at}: {e:?}"
        );
    }
    // None of the refusals moved the anti-replay state: the genuine frame is taken.
    let mut good = frame.clone();
    let f = tc::read_secured(&mut good, &mut rx).unwrap();
    assert_eq!(&good[f.data.0..f.data.1], &packet[..]);
    // Taken once only.
    let mut again = frame.clone();
    assert_eq!(
        tc::read_secured(&mut again, &mut rx),
        Err(TcError::Sdls(SdlsError::Replay))
    );
}

#[test]
fn a_frame_with_a_changed_header_and_a_good_crc_fails_the_mac() {
    let (mut tx, mut rx) = pair(1);
    let mut frame = tc_frame(&mut tx, FrameType::Ad, 3, b"abc");
    frame[4] = 4; // N(S) 3 → 4, the FECF recomputed: only SDLS can tell.
    let n = frame.len() - 2;
    let crc = FECF.checksum(&frame[..n]).to_be_bytes();
    frame[n..].copy_from_slice(&crc);
    assert_eq!(
        tc::read_secured(&mut frame, &mut rx),
        Err(TcError::Sdls(SdlsError::BadMac))
    );
    assert_eq!((rx.refused(), rx.bad_mac()), (1, 1));
}

#[test]
fn tc_frames_refuse_their_length_spacecraft_and_channel() {
    let (mut tx, mut rx) = pair(1);
    let frame = tc_frame(&mut tx, FrameType::Ad, 0, b"abc");
    let mut long = frame.clone();
    long.push(0);
    assert_eq!(
        tc::read_secured(&mut long, &mut rx),
        Err(TcError::Frame(FrameError::TooLong))
    );
    let mut short = frame[..frame.len() - 1].to_vec();
    assert_eq!(
        tc::read_secured(&mut short, &mut rx),
        Err(TcError::Frame(FrameError::TooShort))
    );
    let rewrite = |f: &[u8], h: TcHeader| {
        let mut g = f.to_vec();
        g[..5].copy_from_slice(&h.encode());
        let n = g.len() - 2;
        let crc = FECF.checksum(&g[..n]).to_be_bytes();
        g[n..].copy_from_slice(&crc);
        g
    };
    let h = TcHeader::decode(&frame).unwrap();
    let mut other = rewrite(&frame, TcHeader { scid: 0x0F2, ..h });
    assert_eq!(
        tc::read_secured(&mut other, &mut rx),
        Err(TcError::Frame(FrameError::WrongSpacecraft))
    );
    let mut vc = rewrite(&frame, TcHeader { vcid: 1, ..h });
    assert_eq!(
        tc::read_secured(&mut vc, &mut rx),
        Err(TcError::Frame(FrameError::WrongChannel))
    );
    assert!(
        tc::write_secured(
            FrameType::Ad,
            0,
            &[0; tc::DATA_MAX + 1],
            &mut tx,
            &mut [0; 2048]
        )
        .is_err()
    );
    assert_eq!(
        tc::write_secured(FrameType::Ad, 0, b"abc", &mut tx, &mut [0; 20]),
        Err(TcError::Frame(FrameError::NoRoom))
    );
}

/// The downlink's anti-replay window outlasts a long gap: telemetry frames lost by the
/// ten thousand (a pass missed) do not lock the ground out, and one beyond the window does.
#[test]
fn the_downlinks_window_outlasts_a_gap_in_telemetry() {
    let c = super::onboard::downlink_sa(&TEST_KEY);
    let mut rx = SecurityAssociation::new(&c, 1, None);
    let frame = |first_arsn: u64| {
        let mut tx = SecurityAssociation::new(&c, first_arsn, None);
        let mut f = vec![0x5A; 5 + sdls::OVERHEAD + 3];
        let end = tx.protect(&mut f, 5, 3).unwrap();
        (f, end)
    };
    let (mut f, end) = frame(1);
    assert!(rx.unprotect(&mut f, 5, end).is_ok());
    let (mut f, end) = frame(1 + 60_000);
    assert!(rx.unprotect(&mut f, 5, end).is_ok(), "60 000 frames lost");
    let (mut f, end) = frame(60_001 + (1 << 16) + 1);
    assert_eq!(rx.unprotect(&mut f, 5, end), Err(SdlsError::OutOfWindow));
}

/// Each frame refusal says what failed in its own words.
#[test]
fn frame_errors_say_what_failed() {
    let all = [
        FrameError::TooShort,
        FrameError::TooLong,
        FrameError::BadCrc,
        FrameError::BadVersion,
        FrameError::WrongSpacecraft,
        FrameError::WrongChannel,
        FrameError::BadControl,
        FrameError::NoRoom,
    ];
    let texts: std::collections::BTreeSet<&str> = all.iter().map(|e| e.text()).collect();
    assert_eq!(texts.len(), all.len(), "{texts:?}");
    assert!(FrameError::BadCrc.text().contains("CRC"));
    assert!(FrameError::WrongSpacecraft.text().contains("spacecraft"));
    assert!(FrameError::TooShort.text().contains("short"));
}

/// The security header and trailer's bounds to the octet, a fresh association's counts, and
/// ARSN 0, which no sender uses: refused as a replay by a fresh receiver, its MAC right.
#[test]
fn sdls_bounds_to_the_octet_and_arsn_zero() {
    let c = sa_config(7);
    let mut tx = SecurityAssociation::new(&c, 1, None);
    let mut rx = SecurityAssociation::new(&c, 1, None);
    assert_eq!(tx.spi(), 7);
    assert_eq!((rx.refused(), rx.bad_mac(), rx.replayed()), (0, 0, 0));
    // A 5-octet frame header, the security header, 3 octets of data and the MAC, filling the
    // buffer exactly.
    let (at, n) = (5, 3);
    let mut f = vec![0xAB; at + sdls::OVERHEAD + n];
    let end = tx.protect(&mut f, at, n).unwrap();
    assert_eq!(end, f.len());
    assert_eq!(
        rx.unprotect(&mut f.clone(), at, end + 1),
        Err(SdlsError::TooShort),
        "past the buffer"
    );
    assert_eq!(
        rx.unprotect(&mut f.clone(), at, at + sdls::OVERHEAD - 1),
        Err(SdlsError::TooShort),
        "short of the header and trailer"
    );
    let data = at + sdls::HEADER_LEN;
    assert_eq!(rx.unprotect(&mut f, at, end), Ok(data..data + n));
    // An empty data field: the header and trailer exactly.
    let mut e = vec![0; at + sdls::OVERHEAD];
    let end = tx.protect(&mut e, at, 0).unwrap();
    assert_eq!(rx.unprotect(&mut e, at, end), Ok(data..data));
    assert_eq!(
        (rx.refused(), rx.bad_mac(), rx.last_arsn()),
        (2, 0, Some(2))
    );
    // ARSN 0, sealed by hand with the right key.
    let mut fresh = SecurityAssociation::new(&c, 1, None);
    let mut z = vec![0u8; at + sdls::OVERHEAD + n];
    let mut iv = [0u8; sdls::IV_LEN];
    iv[..sdls::IV_FIXED_LEN].copy_from_slice(&c.iv_fixed);
    z[at..at + sdls::SPI_LEN].copy_from_slice(&7u16.to_be_bytes());
    z[at + sdls::SPI_LEN..data].copy_from_slice(&iv);
    let (aad, rest) = z.split_at_mut(data);
    let mac = sdls::seal(&TEST_KEY, &iv, aad, &mut rest[..n]);
    rest[n..].copy_from_slice(&mac);
    let end = z.len();
    assert_eq!(
        fresh.unprotect(&mut z.clone(), at, end),
        Err(SdlsError::Replay)
    );
    assert_eq!((fresh.replayed(), fresh.bad_mac()), (1, 0));
    // The refusal left the anti-replay state as it was.
    assert_eq!(fresh.last_arsn(), None);
}

/// Each refusal says what failed in its own words; a configuration's and an association's
/// debug output name the SPI and the counters, never the key.
#[test]
fn sdls_errors_say_what_failed_and_debug_output_leaves_the_key_out() {
    let all = [
        SdlsError::TooShort,
        SdlsError::UnknownSpi(3),
        SdlsError::Replay,
        SdlsError::OutOfWindow,
        SdlsError::BadMac,
        SdlsError::Exhausted,
    ];
    let texts: std::collections::BTreeSet<&str> = all.iter().map(|e| e.text()).collect();
    assert_eq!(texts.len(), all.len(), "{texts:?}");
    assert!(SdlsError::BadMac.text().contains("MAC"));
    assert!(SdlsError::Replay.text().contains("replay"));
    assert!(SdlsError::TooShort.text().contains("too short"));
    let c = sa_config(7);
    let d = format!("{c:?}");
    assert!(d.contains("spi: 7") && d.contains("window: 16"), "{d}");
    let key_bytes = format!("{:?}", TEST_KEY);
    assert!(!d.contains("key") && !d.contains(&key_bytes[1..20]), "{d}");
    let sa = SecurityAssociation::new(&c, 5, None);
    let d = format!("{sa:?}");
    assert!(d.contains("spi: 7") && d.contains("next: 5"), "{d}");
    assert!(!d.contains(&key_bytes[1..20]), "{d}");
}

#[test]
fn sdls_refuses_a_wrong_key_a_replay_and_a_jump_and_counts_them() {
    let (mut tx, mut rx) = pair(1);
    let mut forged_sa = SecurityAssociation::new(
        &SaConfig {
            key: [0x5A; 32],
            ..sa_config(1)
        },
        1,
        None,
    );
    let mut forged = tc_frame(&mut forged_sa, FrameType::Ad, 0, b"set_mode safe");
    assert_eq!(
        tc::read_secured(&mut forged, &mut rx),
        Err(TcError::Sdls(SdlsError::BadMac))
    );
    let mut other_spi = SecurityAssociation::new(&sa_config(9), 1, None);
    let mut f = tc_frame(&mut other_spi, FrameType::Ad, 0, b"x");
    assert_eq!(
        tc::read_secured(&mut f, &mut rx),
        Err(TcError::Sdls(SdlsError::UnknownSpi(9)))
    );
    let f1 = tc_frame(&mut tx, FrameType::Ad, 0, b"one");
    let f2 = tc_frame(&mut tx, FrameType::Ad, 1, b"two");
    assert!(tc::read_secured(&mut f2.clone(), &mut rx).is_ok());
    // Older than the last taken: a replay even if never seen.
    assert_eq!(
        tc::read_secured(&mut f1.clone(), &mut rx),
        Err(TcError::Sdls(SdlsError::Replay))
    );
    // A jump beyond the window (16).
    let mut far = SecurityAssociation::new(&sa_config(1), 2 + 17, None);
    let mut f = tc_frame(&mut far, FrameType::Ad, 2, b"far");
    assert_eq!(
        tc::read_secured(&mut f, &mut rx),
        Err(TcError::Sdls(SdlsError::OutOfWindow))
    );
    let mut near = SecurityAssociation::new(&sa_config(1), 2 + 16, None);
    assert!(tc::read_secured(&mut tc_frame(&mut near, FrameType::Ad, 2, b"n"), &mut rx).is_ok());
    assert_eq!(rx.last_arsn(), Some(18));
    assert_eq!((rx.refused(), rx.bad_mac(), rx.replayed()), (4, 1, 2));
}

fn tm_packet(apid: u16, seq: u16, data_len: usize) -> Vec<u8> {
    let n = (data_len - 1) as u16;
    let mut p = vec![
        (apid >> 8) as u8 | 0x08,
        apid as u8,
        0xC0 | (seq >> 8) as u8,
        seq as u8,
        (n >> 8) as u8,
        n as u8,
    ];
    p.extend((0..data_len).map(|i| i as u8));
    p
}

#[test]
fn tm_frames_carry_whole_packets_idle_fill_and_the_clcw() {
    let (mut tx, mut rx) = pair(2);
    let mut framer = TmFramer::new();
    let a = tm_packet(0x65, 1, 20);
    let b = tm_packet(0x65, 2, 33);
    let mut field = DataField::new();
    assert!(field.push(&a) && field.push(&b));
    let clcw = Farm::new(0, 64).clcw();
    let mut out = [0u8; tm::TM_FRAME_LEN];
    framer
        .write(tm::vc::EVENTS, Some(&mut field), clcw, &mut tx, &mut out)
        .unwrap();
    let h = TmHeader::decode(&out).unwrap();
    assert_eq!(
        (h.scid, h.vcid, h.ocf, h.mcfc, h.vcfc, h.fhp),
        (SPACECRAFT_ID, 1, true, 0, 0, 0)
    );
    let mut got = out;
    let f = tm::read_secured(&mut got, &mut rx).unwrap();
    assert_eq!(f.clcw, Some(clcw));
    let packets: Vec<&[u8]> = tm::packets(&got[f.data.0..f.data.1]).collect();
    assert_eq!(packets, vec![&a[..], &b[..]]);
    // The idle packet fills the rest exactly.
    let idle = f.data.0 + a.len() + b.len();
    let declared = usize::from(u16::from_be_bytes([got[idle + 4], got[idle + 5]])) + 7;
    assert_eq!(idle + declared, f.data.1);
    assert_eq!(
        u16::from_be_bytes([got[idle], got[idle + 1]]) & 0x7FF,
        0x7FF
    );

    // An idle frame on its channel: the counters go on per channel and for the master channel.
    framer
        .write(tm::vc::IDLE, None, clcw, &mut tx, &mut out)
        .unwrap();
    let h = TmHeader::decode(&out).unwrap();
    assert_eq!((h.vcid, h.mcfc, h.vcfc, h.fhp), (7, 1, 0, tm::FHP_IDLE));
    let mut got = out;
    let f = tm::read_secured(&mut got, &mut rx).unwrap();
    assert_eq!(tm::packets(&got[f.data.0..f.data.1]).count(), 0);
    framer
        .write(
            tm::vc::EVENTS,
            Some(&mut DataField::new()),
            clcw,
            &mut tx,
            &mut out,
        )
        .unwrap();
    let h = TmHeader::decode(&out).unwrap();
    // A field with no packet makes an idle frame, on whichever channel it goes.
    assert_eq!((h.vcid, h.mcfc, h.vcfc, h.fhp), (1, 2, 1, tm::FHP_IDLE));

    // Damage anywhere is refused: the CRC, or the MAC.
    let mut bad = out;
    bad[30] ^= 4;
    assert_eq!(
        tm::read_secured(&mut bad, &mut rx),
        Err(TmError::Frame(FrameError::BadCrc))
    );
    let mut short = out[..tm::TM_FRAME_LEN - 1].to_vec();
    assert_eq!(
        tm::read_secured(&mut short, &mut rx),
        Err(TmError::Frame(FrameError::TooShort))
    );
    let mut long = out.to_vec();
    long.push(0);
    assert_eq!(
        tm::read_secured(&mut long, &mut rx),
        Err(TmError::Frame(FrameError::TooLong))
    );
}

#[test]
fn a_data_field_leaves_room_for_an_idle_packet_or_none() {
    let mut f = DataField::new();
    let big = tm_packet(1, 0, tm::DATA_LEN - 6);
    assert_eq!(big.len(), tm::DATA_LEN);
    assert!(f.push(&big), "a packet filling the field exactly");
    assert!(!f.push(&tm_packet(1, 0, 1)));
    f.clear();
    // A rest of 1 to 6 octets could hold no idle packet.
    for short in 1..tm::IDLE_MIN {
        let p = tm_packet(1, 0, tm::DATA_LEN - 6 - short);
        assert!(!f.fits(p.len()), "{short}");
        assert!(!f.push(&p));
    }
    let p = tm_packet(1, 0, tm::DATA_LEN - 6 - tm::IDLE_MIN);
    assert!(f.push(&p));
    let field = *f.finish();
    assert_eq!(tm::packets(&field).collect::<Vec<_>>(), vec![&p[..]]);
    // A length running past the field ends the walk.
    let mut broken = field;
    broken[5] = 0xFF;
    broken[4] = 0xFF;
    assert_eq!(tm::packets(&broken).count(), 0);
}

#[test]
fn a_partly_filled_data_field_counts_its_room_from_what_it_holds() {
    let mut f = DataField::new();
    assert_eq!((f.len(), f.is_empty()), (0, true));
    let a = tm_packet(1, 0, 20);
    assert!(f.push(&a));
    assert_eq!((f.len(), f.is_empty()), (a.len(), false));
    let rest = tm::DATA_LEN - a.len();
    assert!(f.fits(rest), "the rest exactly");
    assert!(!f.fits(rest + 1), "one octet past the rest");
    for short in 1..tm::IDLE_MIN {
        assert!(
            !f.fits(rest - short),
            "{short} octets left, too few for an idle packet"
        );
    }
    assert!(f.fits(rest - tm::IDLE_MIN));
    let b = tm_packet(1, 1, rest - 6);
    assert!(f.push(&b));
    assert_eq!(f.len(), tm::DATA_LEN);
    assert!(!f.fits(1));
    f.clear();
    assert_eq!((f.len(), f.is_empty()), (0, true));
}

#[test]
fn the_packet_walk_takes_packets_to_the_fields_last_octet_and_leaves_out_only_idle_ones() {
    // One packet filling the field exactly.
    let big = tm_packet(1, 0, tm::DATA_LEN - 6);
    assert_eq!(tm::packets(&big).collect::<Vec<_>>(), vec![&big[..]]);
    // The shortest packet (7 octets) as the field's last; its header has no flag set, so only
    // its APID (0x065, not idle) says what it is.
    let first = tm_packet(0x65, 0, 30);
    let mut shortest = tm_packet(0x65, 1, 1);
    shortest[0] = 0;
    let field = [first.clone(), shortest.clone()].concat();
    assert_eq!(
        tm::packets(&field).collect::<Vec<_>>(),
        vec![&first[..], &shortest[..]]
    );
    // An idle packet is left out whatever its flags, and the walk goes on past it.
    let mut idle = tm_packet(tm::IDLE_APID, 0, 3);
    assert_eq!(idle[0] & 0x08, 0x08, "its secondary header flag is set");
    let field = [idle.clone(), first.clone()].concat();
    assert_eq!(tm::packets(&field).collect::<Vec<_>>(), vec![&first[..]]);
    idle[0] &= 0x07;
    let field = [idle, first.clone()].concat();
    assert_eq!(tm::packets(&field).collect::<Vec<_>>(), vec![&first[..]]);
}

#[test]
fn the_longest_frames_fit_the_standards_limits() {
    // The layouts the README states: 6 + 14 + 145 + 16 + 4 + 2, and 5 + 14 + 142 + 16 + 2.
    assert_eq!((tm::DATA_LEN, tm::TM_FRAME_LEN), (145, 187));
    assert_eq!(tc::FRAME_MAX, 179);
    const { assert!(tc::FRAME_MAX <= tc::MAX_FRAME_LEN) };
    const { assert!(tm::DATA_LEN >= crate::pus::TM_MAX_LEN + tm::IDLE_MIN) };
    // A TC(11,4) of the uplink's longest goes in one frame.
    let (mut tx, mut rx) = pair(1);
    let data = [0xA5u8; tc::DATA_MAX];
    let mut f = tc_frame(&mut tx, FrameType::Ad, 0, &data);
    assert_eq!(f.len(), tc::FRAME_MAX);
    let r = tc::read_secured(&mut f, &mut rx).unwrap();
    assert_eq!(&f[r.data.0..r.data.1], &data[..]);
    // The shortest secured frame: an Unlock, one octet of data, 5 + 14 + 1 + 16 + 2.
    let unlock = tc_frame(&mut tx, FrameType::Bc, 0, &[0]);
    assert_eq!((unlock.len(), tc::FRAME_MIN), (38, 38));
}

#[test]
fn farm_takes_frames_in_sequence_only() {
    let mut farm = Farm::new(0, 64);
    assert_eq!(farm.frame_ad(0, true), FarmAction::Accept);
    assert_eq!(farm.frame_ad(1, true), FarmAction::Accept);
    assert_eq!(farm.vr(), 2);
    assert!(!farm.clcw().retransmit);
    // A retransmission of one taken.
    assert_eq!(farm.frame_ad(1, true), FarmAction::Discard(Discard::Behind));
    assert!(!farm.clcw().retransmit);
    // Frame 2 lost: 3 is ahead, and FOP-1 is told to go back.
    assert_eq!(farm.frame_ad(3, true), FarmAction::Discard(Discard::Ahead));
    let c = farm.clcw();
    assert!(c.retransmit && !c.lockout && !c.wait);
    assert_eq!(c.report, 2);
    assert_eq!(farm.frame_ad(2, true), FarmAction::Accept);
    assert!(!farm.clcw().retransmit);
    assert_eq!(farm.state(), FarmState::Open);
}

#[test]
fn farm_window_edges_and_wrap() {
    // W = 64: PW = NW = 32. Ahead 1..=31 retransmit, behind 1..=32 discard, else lockout.
    for (vr, ns, want) in [
        (0u8, 31u8, Discard::Ahead),
        (0, 32, Discard::Lockout),
        (0, 224, Discard::Behind),
        (0, 223, Discard::Lockout),
        (250, 24, Discard::Ahead), // 250 + 30 wraps to 24
        (250, 25, Discard::Ahead),
        (250, 26, Discard::Lockout),
        (5, 229, Discard::Behind), // 5 − 32
        (5, 228, Discard::Lockout),
    ] {
        let mut farm = Farm::new(0, 64);
        farm.control(ControlCommand::SetVr(vr));
        assert_eq!(
            farm.frame_ad(ns, true),
            FarmAction::Discard(want),
            "V(R) {vr}, N(S) {ns}"
        );
        assert_eq!(farm.state() == FarmState::Lockout, want == Discard::Lockout);
    }
    let mut farm = Farm::new(0, 64);
    farm.control(ControlCommand::SetVr(255));
    assert_eq!(farm.frame_ad(255, true), FarmAction::Accept);
    assert_eq!(farm.vr(), 0);
    assert_eq!(farm.frame_ad(0, true), FarmAction::Accept);
    // An odd or too small window is made even and at least 2.
    let mut narrow = Farm::new(0, 3);
    assert_eq!(
        narrow.frame_ad(1, true),
        FarmAction::Discard(Discard::Lockout)
    );
    let mut narrow = Farm::new(0, 0);
    assert_eq!(
        narrow.frame_ad(255, true),
        FarmAction::Discard(Discard::Behind)
    );
}

#[test]
fn farm_lockout_is_cleared_by_unlock_only() {
    let mut farm = Farm::new(3, 64);
    assert_eq!(
        farm.frame_ad(100, true),
        FarmAction::Discard(Discard::Lockout)
    );
    assert!(farm.clcw().lockout);
    assert_eq!(farm.frame_ad(0, true), FarmAction::Discard(Discard::Locked));
    assert_eq!(
        farm.control(ControlCommand::SetVr(0)),
        FarmAction::Discard(Discard::SetVrInLockout)
    );
    assert_eq!(farm.state(), FarmState::Lockout);
    // Type-BD frames still go through, and count.
    assert_eq!(farm.frame_bd(), FarmAction::Accept);
    assert_eq!(farm.control(ControlCommand::Unlock), FarmAction::Control);
    let c = farm.clcw();
    assert!(!c.lockout && !c.retransmit && !c.wait);
    assert_eq!((c.vcid, c.report, c.farm_b), (3, 0, 3));
    assert_eq!(farm.frame_ad(0, true), FarmAction::Accept);
    // Set V(R) when open moves V(R) and clears retransmit.
    farm.frame_ad(5, true);
    assert!(farm.clcw().retransmit);
    assert_eq!(farm.control(ControlCommand::SetVr(40)), FarmAction::Control);
    assert_eq!((farm.vr(), farm.clcw().retransmit), (40, false));
    // Four Type-B frames so far (Set V(R) twice, BD, Unlock): the FARM-B counter is modulo 4.
    assert_eq!(farm.clcw().farm_b, 0);
    farm.frame_bd();
    assert_eq!(farm.clcw().farm_b, 1);
}

#[test]
fn farm_waits_without_room_until_released() {
    let mut farm = Farm::new(0, 64);
    assert_eq!(
        farm.frame_ad(0, false),
        FarmAction::Discard(Discard::NoBuffer)
    );
    let c = farm.clcw();
    assert!(c.wait && c.retransmit);
    assert_eq!(farm.state(), FarmState::Wait);
    // Still waiting: even with room now, nothing until the buffer is released.
    assert_eq!(
        farm.frame_ad(0, true),
        FarmAction::Discard(Discard::NoBuffer)
    );
    assert_eq!(farm.frame_ad(1, true), FarmAction::Discard(Discard::Ahead));
    farm.buffer_released();
    assert_eq!(farm.state(), FarmState::Open);
    assert_eq!(farm.frame_ad(0, true), FarmAction::Accept);
    assert!(!farm.clcw().retransmit && !farm.clcw().wait);
    // An Unlock also clears a wait.
    farm.frame_ad(1, false);
    farm.control(ControlCommand::Unlock);
    assert_eq!(farm.state(), FarmState::Open);
}

/// What one frame FOP-1 emitted does to FARM-1: `Some(data)` when taken.
fn deliver(farm: &mut Farm, t: &Transmit<'_>) -> Option<Vec<u8>> {
    match t.kind {
        FrameType::Ad => {
            (farm.frame_ad(t.seq, true) == FarmAction::Accept).then(|| t.data.to_vec())
        }
        FrameType::Bc => {
            farm.control(ControlCommand::decode(t.data).unwrap());
            None
        }
        FrameType::Bd => None,
    }
}

#[test]
fn fop_goes_back_on_the_retransmit_flag() {
    let (mut fop, mut farm) = fop_sending(2.0, 4, 5);
    let (_, mut taken) = transmit_losing(&mut fop, &mut farm, 2);
    assert_eq!(taken, vec![vec![0], vec![1]]);
    fop.clcw(0.1, &farm.clcw());
    assert_eq!(fop.state(), FopState::RetransmitWithoutWait);
    assert_eq!(fop.outstanding(), 3);
    // The flag stays up in every CLCW until frame 2 arrives: one go-back only.
    fop.clcw(0.2, &farm.clcw());
    let mut again = Vec::new();
    fop.transmit(|t| {
        assert!(t.retransmission);
        again.push(t.seq);
        taken.extend(deliver(&mut farm, &t));
    });
    assert_eq!(again, vec![2, 3, 4]);
    fop.clcw(0.3, &farm.clcw());
    assert_eq!(fop.state(), FopState::Active);
    assert_eq!(fop.outstanding(), 0);
    assert_eq!(taken, (0..5u8).map(|i| vec![i]).collect::<Vec<_>>());
    let s = fop.stats();
    assert_eq!((s.sent, s.retransmitted, s.acknowledged), (5, 3, 5));
}

#[test]
fn fop_retransmits_on_its_timer_and_alerts_at_the_limit() {
    let mut fop: Fop<4> = Fop::new(4, 1.0, 3);
    fop.start_at(10);
    fop.send(0.0, b"x").unwrap();
    let mut n = 0;
    fop.transmit(|_| n += 1);
    fop.tick(0.5);
    fop.transmit(|_| n += 1);
    assert_eq!(n, 1, "nothing again before T1");
    fop.tick(1.0);
    fop.transmit(|t| {
        assert_eq!((t.seq, t.retransmission), (10, true));
        n += 1;
    });
    assert_eq!(n, 2);
    fop.tick(2.0);
    fop.transmit(|_| n += 1);
    assert_eq!(n, 3);
    // Third expiry: the limit of three transmissions is spent.
    fop.tick(3.0);
    assert_eq!(fop.state(), FopState::Initial);
    assert_eq!(fop.last_alert(), Some(Alert::Limit));
    assert_eq!(fop.send(3.0, b"y"), Err(FopError::NotActive));
    let s = fop.stats();
    assert_eq!(
        (s.sent, s.retransmitted, s.timeouts, s.alerts),
        (1, 2, 3, 1)
    );
}

#[test]
fn fop_window_bounds_the_unacknowledged() {
    let mut fop: Fop<4> = Fop::new(2, 1.0, 3);
    assert_eq!(fop.send(0.0, b"a"), Err(FopError::NotActive));
    fop.start_at(0);
    fop.send(0.0, b"a").unwrap();
    fop.send(0.0, b"b").unwrap();
    assert!(!fop.ready());
    assert_eq!(fop.send(0.0, b"c"), Err(FopError::WindowFull));
    assert_eq!(
        fop.send(0.0, &[0; tc::DATA_MAX + 1]),
        Err(FopError::WindowFull)
    );
    let mut farm = Farm::new(0, 64);
    fop.transmit(|t| {
        deliver(&mut farm, &t);
    });
    fop.clcw(0.1, &farm.clcw());
    assert!(fop.ready());
    assert_eq!(
        fop.send(0.2, &[0; tc::DATA_MAX + 1]),
        Err(FopError::TooLong)
    );
}

#[test]
fn fop_alerts_on_lockout_and_is_restarted_by_unlock() {
    let mut fop: Fop<4> = Fop::new(4, 1.0, 3);
    let mut farm = Farm::new(0, 64);
    farm.frame_ad(99, true); // someone else's frame locked FARM-1 out
    fop.start_at(0);
    fop.send(0.0, b"a").unwrap();
    fop.transmit(|t| {
        deliver(&mut farm, &t);
    });
    fop.clcw(0.1, &farm.clcw());
    assert_eq!(fop.last_alert(), Some(Alert::Lockout));
    assert_eq!(fop.state(), FopState::Initial);
    fop.start_with_unlock(1.0);
    assert_eq!(fop.state(), FopState::InitialisingWithBc);
    // The Unlock is lost once: T1 sends it again.
    fop.transmit(|t| assert_eq!((t.kind, t.data), (FrameType::Bc, &[0u8][..])));
    fop.clcw(1.1, &farm.clcw());
    assert_eq!(fop.state(), FopState::InitialisingWithBc);
    fop.tick(2.0);
    fop.transmit(|t| {
        deliver(&mut farm, &t);
    });
    fop.clcw(2.1, &farm.clcw());
    assert_eq!(fop.state(), FopState::Active);
    assert_eq!(fop.vs(), farm.vr());
    let seq = fop.send(2.2, b"b").unwrap();
    let mut taken = Vec::new();
    fop.transmit(|t| taken.extend(deliver(&mut farm, &t)));
    assert_eq!((seq, taken), (0, vec![b"b".to_vec()]));
    assert_eq!(fop.stats().control, 2);
}

#[test]
fn fop_starts_with_set_vr_and_refuses_an_impossible_report() {
    let mut fop: Fop<4> = Fop::new(4, 1.0, 3);
    let mut farm = Farm::new(0, 64);
    fop.start_with_set_vr(0.0, 200);
    fop.transmit(|t| {
        assert_eq!(t.data, &[0x82, 0, 200]);
        deliver(&mut farm, &t);
    });
    fop.clcw(0.1, &farm.clcw());
    assert_eq!((fop.state(), farm.vr()), (FopState::Active, 200));
    fop.send(0.2, b"a").unwrap();
    // A CLCW acknowledging two frames when one was sent.
    let mut c = farm.clcw();
    c.report = 202;
    fop.clcw(0.3, &c);
    assert_eq!(fop.last_alert(), Some(Alert::BadReport));
}

#[test]
fn fop_holds_while_farm_waits() {
    let mut fop: Fop<4> = Fop::new(4, 1.0, 5);
    let mut farm = Farm::new(0, 64);
    fop.start_at(0);
    fop.send(0.0, b"a").unwrap();
    fop.transmit(|t| {
        assert_eq!(
            farm.frame_ad(t.seq, false),
            FarmAction::Discard(Discard::NoBuffer)
        )
    });
    fop.clcw(0.1, &farm.clcw());
    assert_eq!(fop.state(), FopState::RetransmitWithWait);
    fop.tick(1.0);
    let mut n = 0;
    fop.transmit(|_| n += 1);
    assert_eq!(n, 0, "nothing goes out while FARM-1 waits");
    farm.buffer_released();
    fop.clcw(1.1, &farm.clcw());
    assert_eq!(fop.state(), FopState::RetransmitWithoutWait);
    let mut taken = Vec::new();
    fop.transmit(|t| taken.extend(deliver(&mut farm, &t)));
    assert_eq!(taken, vec![b"a".to_vec()]);
    fop.clcw(1.2, &farm.clcw());
    assert_eq!(fop.state(), FopState::Active);
}

/// FOP-1 with a window of 8, timer `t1` (s) and transmission limit `limit`, started at
/// V(S) 0 with `n` one-octet frames (0, 1, …) queued at 0 s, and a FARM-1 expecting them.
fn fop_sending(t1: f64, limit: u32, n: u8) -> (Fop<8>, Farm) {
    let mut fop = Fop::new(8, t1, limit);
    fop.start_at(0);
    for i in 0..n {
        assert_eq!(fop.send(0.0, &[i]), Ok(i), "numbered from V(S)");
    }
    (fop, Farm::new(0, 64))
}

/// Hands FOP-1's due frames to FARM-1, all but N(S) `lost`: the N(S) sent, the data taken.
fn transmit_losing(fop: &mut Fop<8>, farm: &mut Farm, lost: u8) -> (Vec<u8>, Vec<Vec<u8>>) {
    let (mut sent, mut taken) = (Vec::new(), Vec::new());
    fop.transmit(|t| {
        sent.push(t.seq);
        if t.seq != lost {
            taken.extend(deliver(farm, &t));
        }
    });
    (sent, taken)
}

/// T1 runs from each instant it is set: a control command's from its start and from each
/// resend, and the transmission limit counts the resends.
#[test]
fn fop_resends_a_control_command_on_its_timer_and_gives_up_at_the_limit() {
    let mut fop: Fop<4> = Fop::new(4, 2.0, 3);
    fop.start_with_set_vr(10.0, 7);
    let mut sent = 0;
    fop.transmit(|t| {
        assert_eq!((t.kind, t.data), (FrameType::Bc, &[0x82, 0, 7][..]));
        sent += 1;
    });
    // Done only when a CLCW shows V(R) = 7 and no lockout: neither alone.
    for c in [
        Clcw {
            report: 0,
            ..Clcw::default()
        },
        Clcw {
            report: 7,
            lockout: true,
            ..Clcw::default()
        },
    ] {
        fop.clcw(10.5, &c);
        assert_eq!(fop.state(), FopState::InitialisingWithBc, "{c:?}");
    }
    for (now, resends, timeouts) in [
        (11.9, 1, 0),
        (12.0, 2, 1),
        (13.9, 2, 1),
        (14.0, 3, 2),
        (15.9, 3, 2),
    ] {
        fop.tick(now);
        fop.transmit(|_| sent += 1);
        assert_eq!(
            (sent, fop.stats().timeouts, fop.state()),
            (resends, timeouts, FopState::InitialisingWithBc),
            "at {now} s"
        );
    }
    // Three transmissions are the limit: the third expiry is an alert.
    fop.tick(16.0);
    assert_eq!(
        (fop.state(), fop.last_alert(), fop.stats().control),
        (FopState::Initial, Some(Alert::Limit), 3)
    );
}

/// A go-back restarts T1 from its own instant, an acknowledgement restarts it and the count
/// of transmissions.
#[test]
fn fop_timer_restarts_at_a_go_back_and_at_an_acknowledgement() {
    let (mut fop, mut farm) = fop_sending(2.0, 2, 3);
    // Frame 0 is lost: FARM-1 discards 1 and 2 as ahead and raises the flag.
    transmit_losing(&mut fop, &mut farm, 0);
    fop.clcw(0.5, &farm.clcw());
    assert_eq!(fop.state(), FopState::RetransmitWithoutWait);
    // The go-back: 0 and 1 arrive, 2 is lost again.
    let (_, taken) = transmit_losing(&mut fop, &mut farm, 2);
    assert_eq!(taken, vec![vec![0], vec![1]]);
    fop.tick(2.4);
    assert_eq!(fop.stats().timeouts, 0, "T1 runs from the go-back at 0.5 s");
    // Two acknowledged at 2.45 s: T1 from there, and the count back to one transmission, so
    // that the expiry at 4.45 s is a go-back, not the limit.
    fop.clcw(2.45, &farm.clcw());
    assert_eq!((fop.outstanding(), fop.state()), (1, FopState::Active));
    fop.tick(4.4);
    assert_eq!(fop.stats().timeouts, 0, "T1 runs from the acknowledgement");
    fop.tick(4.45);
    let mut again = Vec::new();
    fop.transmit(|t| again.push((t.seq, t.retransmission)));
    assert_eq!(
        (again, fop.stats().timeouts, fop.last_alert()),
        (vec![(2, true)], 1, None)
    );
}

/// The retransmit flag stays up until the missing frame comes: one go-back per loss, and a
/// new one when, with frames acknowledged since, the flag is up again.
#[test]
fn fop_goes_back_once_per_loss_and_again_for_a_new_loss() {
    let (mut fop, mut farm) = fop_sending(10.0, 2, 5);
    // Frame 1 is lost: 0 taken, 2 to 4 discarded ahead.
    transmit_losing(&mut fop, &mut farm, 1);
    fop.clcw(0.1, &farm.clcw());
    // The same report again, nothing new acknowledged: no second go-back, which at a limit of
    // two transmissions would be an alert.
    fop.clcw(0.2, &farm.clcw());
    assert_eq!(fop.last_alert(), None);
    // The go-back: 1 and 2 arrive, 3 is lost again and 4 discarded ahead.
    let (resent, _) = transmit_losing(&mut fop, &mut farm, 3);
    assert_eq!(resent, vec![1, 2, 3, 4]);
    fop.clcw(0.3, &farm.clcw());
    let mut again = Vec::new();
    fop.transmit(|t| again.push(t.seq));
    assert_eq!((again, fop.last_alert()), (vec![3, 4], None));
    assert_eq!((fop.vs(), fop.outstanding()), (5, 2));
}

/// A report that acknowledges everything with the flag still up leaves nothing to go back to:
/// no go-back, so no transmission counted (at a limit of one it would be an alert).
#[test]
fn fop_does_not_go_back_with_nothing_outstanding() {
    let mut fop: Fop<4> = Fop::new(4, 1.0, 1);
    fop.start_at(0);
    fop.send(0.0, b"a").unwrap();
    fop.transmit(|_| {});
    fop.clcw(
        0.1,
        &Clcw {
            report: 1,
            retransmit: true,
            ..Clcw::default()
        },
    );
    assert_eq!(
        (fop.outstanding(), fop.last_alert()),
        (0, None),
        "nothing outstanding"
    );
    fop.tick(5.0);
    assert_eq!(fop.stats().timeouts, 0, "and no timer running");
}

/// While FARM-1 waits, each expiry of T1 counts as a transmission and sends nothing; the limit
/// ends it.
#[test]
fn fop_counts_its_timer_while_farm_waits_and_gives_up_at_the_limit() {
    let mut fop: Fop<4> = Fop::new(4, 1.0, 3);
    let mut farm = Farm::new(0, 64);
    fop.start_at(0);
    fop.send(0.0, b"a").unwrap();
    fop.transmit(|t| {
        farm.frame_ad(t.seq, false);
    });
    fop.clcw(0.1, &farm.clcw());
    for (now, timeouts) in [(0.9, 0), (1.0, 1), (1.9, 1), (2.0, 2), (2.9, 2)] {
        fop.tick(now);
        assert_eq!(
            (fop.stats().timeouts, fop.state()),
            (timeouts, FopState::RetransmitWithWait),
            "at {now} s"
        );
    }
    fop.tick(3.0);
    assert_eq!(fop.last_alert(), Some(Alert::Limit));
}

/// Started again, FOP-1 forgets the frames it had and its timer, and numbers from the new V(S).
#[test]
fn fop_started_again_forgets_what_it_had_sent() {
    let mut fop: Fop<4> = Fop::new(4, 1.0, 3);
    fop.start_at(0);
    fop.send(0.0, b"a").unwrap();
    fop.send(0.0, b"b").unwrap();
    assert_eq!((fop.outstanding(), fop.vs()), (2, 2));
    fop.start_at(40);
    assert_eq!((fop.outstanding(), fop.vs()), (0, 40));
    let mut n = 0;
    fop.transmit(|_| n += 1);
    fop.tick(5.0);
    assert_eq!((n, fop.stats().timeouts), (0, 0));
    assert_eq!(fop.send(5.0, b"c"), Ok(40));
}

#[test]
fn cop1_delivers_everything_once_in_order_over_a_lossy_link() {
    // Losses both ways (frames up, CLCWs down), a seeded generator: what FARM-1 hands on must be
    // exactly what FOP-1 was given, each once, in order.
    for seed in 1..=20u64 {
        let mut rng = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let mut lost = move |p: u64| {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            rng % 100 < p
        };
        let mut fop: Fop<16> = Fop::new(10, 0.5, 1000);
        let mut farm = Farm::new(0, 64);
        fop.start_at(0);
        let mut next = 0u32;
        let mut taken: Vec<u32> = Vec::new();
        let mut t = 0.0;
        while taken.len() < 300 && t < 1000.0 {
            while next < 300 && fop.ready() {
                fop.send(t, &next.to_be_bytes()).unwrap();
                next += 1;
            }
            fop.transmit(|f| {
                if !lost(30)
                    && let Some(d) = deliver(&mut farm, &f)
                {
                    taken.push(u32::from_be_bytes(d.try_into().unwrap()));
                }
            });
            if !lost(30) {
                fop.clcw(t, &farm.clcw());
            }
            t += 0.1;
            fop.tick(t);
        }
        assert_eq!(taken, (0..300).collect::<Vec<_>>(), "seed {seed}");
        let s = fop.stats();
        assert_eq!(s.sent, 300);
        assert!(s.retransmitted > 0 && s.alerts == 0, "seed {seed}: {s:?}");
    }
}

#[test]
fn the_robots_end_takes_genuine_frames_once_and_counts_every_refusal() {
    use super::onboard::{OnboardLink, vc_of};
    let up = sa_config(1);
    let down = sa_config(2);
    let mut robot = OnboardLink::new(&up, &down, 1);
    let mut ground = SecurityAssociation::new(&up, 1, None);
    let packet = crate::pus::encode_tc(1, &Command::NoOp {});
    let f0 = tc_frame(&mut ground, FrameType::Ad, 0, &packet);
    assert_eq!(robot.receive(&f0, true), Some(&packet[..]));
    // The same frame again: a replay for SDLS.
    assert_eq!(robot.receive(&f0, true), None);
    // A forged frame (another key), a damaged one, one far too long.
    let mut forger = SecurityAssociation::new(&SaConfig { key: [7; 32], ..up }, 50, None);
    assert_eq!(
        robot.receive(&tc_frame(&mut forger, FrameType::Ad, 1, &packet), true),
        None
    );
    let mut damaged = tc_frame(&mut ground, FrameType::Ad, 1, &packet);
    damaged[9] ^= 1;
    assert_eq!(robot.receive(&damaged, true), None);
    assert_eq!(robot.receive(&[0u8; tc::FRAME_MAX + 1], true), None);
    // Authentic but out of sequence: FARM-1 discards it and asks for a retransmission.
    assert_eq!(
        robot.receive(&tc_frame(&mut ground, FrameType::Ad, 2, &packet), true),
        None
    );
    assert!(robot.clcw().retransmit);
    assert_eq!(
        robot.receive(&tc_frame(&mut ground, FrameType::Ad, 1, &packet), true),
        Some(&packet[..])
    );
    // Far outside the window: lockout, then an Unlock.
    assert_eq!(
        robot.receive(&tc_frame(&mut ground, FrameType::Ad, 150, &packet), true),
        None
    );
    assert_eq!(robot.farm_state(), FarmState::Lockout);
    assert_eq!(robot.stats().lockouts, 1);
    // Another far one while locked out is no second lockout.
    assert_eq!(
        robot.receive(&tc_frame(&mut ground, FrameType::Ad, 151, &packet), true),
        None
    );
    assert_eq!(robot.stats().lockouts, 1);
    assert_eq!(
        robot.receive(&tc_frame(&mut ground, FrameType::Bc, 0, &[0]), true),
        None
    );
    assert_eq!(robot.farm_state(), FarmState::Open);
    let s = robot.stats();
    assert_eq!(
        (
            s.tc_frames,
            s.accepted,
            s.bad_auth,
            s.bad_frame,
            s.replayed,
            s.farm_discarded,
            s.control
        ),
        (10, 2, 1, 2, 1, 3, 1)
    );
    // Telemetry: the CLCW goes down in the OCF, under the downlink's association.
    let mut rx = SecurityAssociation::new(&down, 1, None);
    let hk = [0x08, 0x65, 0xC0, 0, 0, 2, 0x20, 3, 25];
    assert_eq!(vc_of(&hk), tm::vc::HOUSEKEEPING);
    assert_eq!(
        vc_of(&[0x08, 0x65, 0xC0, 0, 0, 2, 0x20, 5, 1]),
        tm::vc::EVENTS
    );
    let mut field = DataField::new();
    assert!(field.push(&hk));
    let mut out = [0u8; tm::TM_FRAME_LEN];
    robot.send(vc_of(&hk), Some(&mut field), &mut out).unwrap();
    let f = tm::read_secured(&mut out, &mut rx).unwrap();
    assert_eq!(f.clcw, Some(robot.clcw()));
    assert_eq!(f.clcw.unwrap().report, 2);
    assert_eq!(tm::packets(&out[f.data.0..f.data.1]).next(), Some(&hk[..]));
    assert_eq!(robot.stats().tm_frames, 1);
}

/// A clear control frame is too short without one octet of command, whatever its CRC, and
/// when cut short of the length its header says.
#[test]
fn a_clear_control_frame_needs_its_command_octet_and_its_whole_length() {
    let header = TcHeader {
        kind: FrameType::Bc,
        scid: SPACECRAFT_ID,
        vcid: tc::TC_VCID,
        len: 7,
        seq: 0,
    };
    let mut f = [0u8; 7];
    f[..5].copy_from_slice(&header.encode());
    let crc = FECF.checksum(&f[..5]);
    f[5..].copy_from_slice(&crc.to_be_bytes());
    assert_eq!(tc::read_clear_control(&f), Err(FrameError::TooShort));
    let mut unlock = [0u8; tc::CLEAR_CONTROL_MAX];
    let n = tc::write_clear_control(ControlCommand::Unlock, &mut unlock).unwrap();
    assert_eq!(
        tc::read_clear_control(&unlock[..n]),
        Ok(ControlCommand::Unlock)
    );
    assert_eq!(
        tc::read_clear_control(&unlock[..n - 1]),
        Err(FrameError::TooShort)
    );
}

/// The robot's telemetry: the downlink's ARSN goes on from the one it was given; an idle frame
/// carries the CLCW at once, again when it changes, otherwise no more often than
/// `CLCW_EVERY_NS`; the longest packet the flight software writes is taken, a longer one is
/// not, and one that does not fit waits for its channel's next frame with nothing else taken.
#[test]
fn the_robots_telemetry_waits_for_room_and_idles_at_the_clcws_pace() {
    use super::onboard::{CLCW_EVERY_NS, OnboardLink};
    use crate::pus::TM_MAX_LEN;
    let up = sa_config(1);
    let mut robot = OnboardLink::new(&up, &sa_config(2), 500);
    assert_eq!(robot.next_tm_arsn(), 500);
    let mut out = [0u8; tm::TM_FRAME_LEN];
    assert_eq!(robot.next_frame(0, &mut out), Some(tm::vc::IDLE));
    assert_eq!(robot.next_tm_arsn(), 501);
    assert_eq!(robot.next_frame(CLCW_EVERY_NS - 1, &mut out), None);
    assert_eq!(
        robot.next_frame(CLCW_EVERY_NS, &mut out),
        Some(tm::vc::IDLE)
    );
    // A telecommand taken moves V(R): the CLCW goes down at once.
    let mut ground = SecurityAssociation::new(&up, 1, None);
    let packet = crate::pus::encode_tc(1, &Command::NoOp {});
    let f = tc_frame(&mut ground, FrameType::Ad, 0, &packet);
    assert!(robot.receive(&f, true).is_some());
    assert_eq!(
        robot.next_frame(CLCW_EVERY_NS + 1, &mut out),
        Some(tm::vc::IDLE)
    );
    assert_eq!(robot.stats().idle_frames, 3);
    // Housekeeping packets of `len` octets.
    let hk = |len: usize| {
        let mut p = vec![0u8; len];
        p[..9].copy_from_slice(&[0x08, 0x65, 0xC0, 0, 0, 2, 0x20, 3, 25]);
        p
    };
    assert!(!robot.take(&hk(TM_MAX_LEN + 1)), "longer than the longest");
    assert!(robot.wants_packet());
    // The longest, until one does not fit the frame and waits.
    let fit = (tm::DATA_LEN - tm::IDLE_MIN) / TM_MAX_LEN;
    for _ in 0..fit {
        assert!(robot.take(&hk(TM_MAX_LEN)));
        assert!(robot.wants_packet());
    }
    assert!(robot.take(&hk(TM_MAX_LEN)));
    assert!(!robot.wants_packet());
    assert!(!robot.take(&hk(20)), "one waits already");
    assert_eq!(
        robot.next_frame(CLCW_EVERY_NS + 2, &mut out),
        Some(tm::vc::HOUSEKEEPING)
    );
    assert!(robot.wants_packet(), "the waiting one is in the next frame");
    assert_eq!(
        robot.next_frame(CLCW_EVERY_NS + 3, &mut out),
        Some(tm::vc::HOUSEKEEPING)
    );
    assert_eq!(robot.next_frame(CLCW_EVERY_NS + 4, &mut out), None);
}

#[test]
fn clear_control_frames_as_yamcs_sends_them_unlock_and_set_vr_only() {
    use super::onboard::OnboardLink;
    let up = sa_config(1);
    let mut robot = OnboardLink::new(&up, &sa_config(2), 1);
    let mut ground = SecurityAssociation::new(&up, 1, None);
    let packet = crate::pus::encode_tc(1, &Command::NoOp {});
    // Yamcs's Unlock: `30 F1 00 07 00 00` and the FECF, 8 octets (bypass and control flags set).
    let mut unlock = [0u8; tc::CLEAR_CONTROL_MAX];
    let n = tc::write_clear_control(ControlCommand::Unlock, &mut unlock).unwrap();
    assert_eq!(
        (n, &unlock[..6]),
        (8, &[0x30, 0xF1, 0x00, 0x07, 0x00, 0x00][..])
    );
    assert_eq!(
        tc::read_clear_control(&unlock[..n]),
        Ok(ControlCommand::Unlock)
    );
    let mut set_vr = [0u8; tc::CLEAR_CONTROL_MAX];
    let m = tc::write_clear_control(ControlCommand::SetVr(7), &mut set_vr).unwrap();
    assert_eq!((m, &set_vr[5..8]), (10, &[0x82, 0x00, 0x07][..]));
    // The longest control command frame in the clear is the Set V(R).
    assert_eq!(m, tc::CLEAR_CONTROL_MAX);
    // Lockout, then a clear Unlock opens FARM-1 again.
    assert_eq!(
        robot.receive(&tc_frame(&mut ground, FrameType::Ad, 150, &packet), true),
        None
    );
    assert_eq!(robot.farm_state(), FarmState::Lockout);
    // Set V(R) is refused in lockout (FARM-1's E8), the Unlock is not.
    assert_eq!(robot.receive(&set_vr[..m], true), None);
    assert_eq!(robot.farm_state(), FarmState::Lockout);
    assert_eq!(robot.receive(&unlock[..n], true), None);
    assert_eq!(robot.farm_state(), FarmState::Open);
    // Set V(R) 7: the next frame taken is N(S) 7.
    assert_eq!(robot.receive(&set_vr[..m], true), None);
    assert_eq!(robot.clcw().report, 7);
    assert_eq!(
        robot.receive(&tc_frame(&mut ground, FrameType::Ad, 7, &packet), true),
        Some(&packet[..])
    );
    // Damaged, of another type, too long, for another channel: each a bad frame, no change.
    let mut bad = set_vr;
    bad[7] = 9;
    assert_eq!(tc::read_clear_control(&bad[..m]), Err(FrameError::BadCrc));
    assert_eq!(robot.receive(&bad[..m], true), None);
    let mut bd = unlock;
    bd[0] = 0x20;
    super::put_fecf(&mut bd, 6).unwrap();
    assert_eq!(
        tc::read_clear_control(&bd[..n]),
        Err(FrameError::BadControl)
    );
    assert_eq!(robot.receive(&bd[..n], true), None);
    let mut vc = unlock;
    vc[2] |= 0x04;
    super::put_fecf(&mut vc, 6).unwrap();
    assert_eq!(
        tc::read_clear_control(&vc[..n]),
        Err(FrameError::WrongChannel)
    );
    let mut long = [0u8; tc::CLEAR_CONTROL_MAX + 2];
    long[..n].copy_from_slice(&unlock[..n]);
    assert_eq!(tc::read_clear_control(&long), Err(FrameError::TooLong));
    assert_eq!(robot.clcw().report, 8);
    let s = robot.stats();
    assert_eq!(
        (s.control, s.farm_discarded, s.bad_frame, s.accepted),
        (2, 2, 2, 1)
    );
}

mod untrusted {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Whatever arrives, the robot's end refuses it without a panic and hands nothing on.
        #[test]
        fn arbitrary_bytes_are_refused(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            let mut robot = super::super::onboard::OnboardLink::new(&sa_config(1), &sa_config(2), 1);
            prop_assert_eq!(robot.receive(&bytes, true), None);
            let mut rx = SecurityAssociation::new(&sa_config(2), 1, None);
            let mut b = bytes.clone();
            prop_assert!(tm::read_secured(&mut b, &mut rx).is_err());
            // The packet walk ends, and every packet it yields lies within the field.
            prop_assert!(tm::packets(&bytes).map(<[u8]>::len).sum::<usize>() <= bytes.len());
        }

        /// A genuine frame with any octets changed is refused: the CRC or the MAC catches it.
        #[test]
        fn changed_frames_are_refused(
            changes in proptest::collection::vec((any::<usize>(), 1u8..=255), 1..6)
        ) {
            let (mut tx, mut rx) = pair(1);
            let packet = crate::pus::encode_tc(3, &Command::NoOp {});
            let mut f = tc_frame(&mut tx, FrameType::Ad, 0, &packet);
            for (at, x) in &changes {
                let n = f.len();
                f[at % n] ^= x;
            }
            if f != tc_frame(&mut pair(1).0, FrameType::Ad, 0, &packet) {
                prop_assert!(tc::read_secured(&mut f, &mut rx).is_err());
            }
        }
    }
}
