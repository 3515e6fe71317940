/// The slice-by-16 CRC against the `crc` crate's (an independent implementation) over
/// every length from 0 to 300 (every tail length, 0 to 18 blocks) of seeded bytes.
#[test]
fn crc32_equals_the_crc_crate_at_every_length() {
    const REFERENCE: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
    let mut x = 0x9E37_79B9_7F4A_7C15u64;
    let bytes: [u8; 300] = core::array::from_fn(|_| {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x as u8
    });
    for n in 0..=bytes.len() {
        assert_eq!(
            crc32(&bytes[..n]),
            REFERENCE.checksum(&bytes[..n]),
            "length {n}"
        );
    }
    assert_eq!(crc32(&[0xff; 64]), REFERENCE.checksum(&[0xff; 64]));
}
use super::*;
use proptest::prelude::*;

fn f64_bits() -> impl Strategy<Value = f64> {
    any::<u64>().prop_map(f64::from_bits)
}

fn pose() -> impl Strategy<Value = Pose2> {
    (f64_bits(), f64_bits(), f64_bits()).prop_map(|(x, y, theta)| Pose2 { x, y, theta })
}

fn switches() -> impl Strategy<Value = GripperSwitches> {
    (any::<bool>(), any::<bool>(), any::<bool>()).prop_map(|(retracted, extended, engaged)| {
        GripperSwitches {
            retracted,
            extended,
            engaged,
        }
    })
}

fn sighting() -> impl Strategy<Value = Option<ObjectSighting>> {
    proptest::option::of((any::<u8>(), pose()).prop_map(|(id, pose)| ObjectSighting { id, pose }))
}

prop_compose! {
    fn sensor_frame()(
        seq in any::<u32>(), stamp in any::<u64>(),
        angle in any::<[i16; 4]>(), rate in any::<[i16; 4]>(),
        g0 in switches(), g1 in switches(),
        tank in any::<u16>(), battery in any::<u16>(),
        vseq in any::<u32>(), vstamp in any::<u64>(),
        base in proptest::option::of(pose()), o0 in sighting(), o1 in sighting(),
    ) -> SensorFrame {
        SensorFrame {
            seq,
            stamp: Instant::from_nanos(stamp),
            joint_angle_adc: angle,
            joint_rate_adc: rate,
            grippers: [g0, g1],
            tank_pressure_adc: tank,
            battery_voltage_adc: battery,
            vision: VisionPacket {
                seq: vseq,
                stamp: Instant::from_nanos(vstamp),
                base,
                objects: [o0, o1],
            },
        }
    }
}

prop_compose! {
    fn actuator_frame()(
        seq in any::<u32>(), dac in any::<[i16; 4]>(), valves in any::<u8>(),
        grippers in 0u8..4,
    ) -> ActuatorFrame {
        ActuatorFrame { seq, motor_dac: dac, valves, gripper_extend: grippers }
    }
}

/// Equality that reads f64 by their bits, so that a NaN round trip counts as one.
fn same_sensor(a: &SensorFrame, b: &SensorFrame) -> bool {
    a.to_wire() == b.to_wire()
        && a.seq == b.seq
        && a.stamp == b.stamp
        && a.grippers == b.grippers
        && a.vision.base.is_some() == b.vision.base.is_some()
        && a.vision.objects.map(|o| o.map(|o| o.id)) == b.vision.objects.map(|o| o.map(|o| o.id))
}

/// Every single-bit flip and every truncation or extension of `bytes` is refused by
/// `decode`, each with the reason it must give.
fn assert_corruption_refused<T: fmt::Debug>(
    bytes: &[u8],
    decode: impl Fn(&[u8]) -> Result<T, WireError>,
) {
    let mut b = bytes.to_vec();
    for bit in 0..b.len() * 8 {
        b[bit / 8] ^= 1 << (bit % 8);
        let r = decode(&b);
        assert!(
            matches!(r, Err(WireError::Crc { .. })),
            "bit {bit} flipped: {r:?}"
        );
        b[bit / 8] ^= 1 << (bit % 8);
    }
    for len in 0..bytes.len() {
        assert_eq!(
            decode(&bytes[..len]).err(),
            Some(WireError::Length {
                expected: bytes.len(),
                got: len
            })
        );
    }
    let mut longer = bytes.to_vec();
    longer.push(0);
    assert!(matches!(decode(&longer), Err(WireError::Length { .. })));
}

proptest! {
    #[test]
    fn sensor_frames_round_trip(f in sensor_frame()) {
        let back = SensorFrame::from_wire(&f.to_wire()).unwrap();
        prop_assert!(same_sensor(&f, &back), "{f:?}\n{back:?}");
    }

    #[test]
    fn finite_sensor_frames_round_trip_exactly(f in sensor_frame()) {
        let finite = |p: &Pose2| p.x.is_finite() && p.y.is_finite() && p.theta.is_finite();
        prop_assume!(f.vision.base.iter().all(finite));
        prop_assume!(f.vision.objects.iter().flatten().all(|o| finite(&o.pose)));
        prop_assert_eq!(SensorFrame::from_wire(&f.to_wire()).unwrap(), f);
    }

    #[test]
    fn actuator_frames_round_trip(f in actuator_frame(), stamp in any::<u64>()) {
        let stamp = Instant::from_nanos(stamp);
        prop_assert_eq!(ActuatorFrame::from_wire(&f.to_wire(stamp)).unwrap(), (f, stamp));
    }

    #[test]
    fn every_bit_flip_and_truncation_of_a_sensor_frame_is_refused(f in sensor_frame()) {
        assert_corruption_refused(&f.to_wire(), SensorFrame::from_wire);
    }

    #[test]
    fn every_bit_flip_and_truncation_of_an_actuator_frame_is_refused(
        f in actuator_frame(), stamp in any::<u64>()
    ) {
        assert_corruption_refused(&f.to_wire(Instant::from_nanos(stamp)), ActuatorFrame::from_wire);
    }
}

/// Re-seals `b` after an edit, so that the check after the CRC is the one that speaks.
fn resealed(mut b: Vec<u8>) -> Vec<u8> {
    seal(&mut b);
    b
}

#[test]
fn a_sealed_frame_of_another_kind_version_or_with_reserved_bits_is_refused() {
    let s = SensorFrame::default().to_wire().to_vec();
    let a = ActuatorFrame::SAFE.to_wire(Instant::EPOCH).to_vec();
    let mut b = a.clone();
    b[0] = SENSOR_KIND;
    assert_eq!(
        ActuatorFrame::from_wire(&resealed(b)).unwrap_err(),
        WireError::Kind {
            expected: ACTUATOR_KIND,
            got: SENSOR_KIND
        }
    );
    let mut b = s.clone();
    b[1] = 2;
    assert_eq!(
        SensorFrame::from_wire(&resealed(b)).unwrap_err(),
        WireError::Version(2)
    );
    for (at, bits) in [(2, 1), (3, 0x80), (32, 0x40), (33, 0x08), (44, 1)] {
        let mut b = s.clone();
        b[at] = bits;
        assert_eq!(
            SensorFrame::from_wire(&resealed(b)).unwrap_err(),
            WireError::Reserved(at),
            "byte {at}"
        );
    }
    for (at, bits) in [(25, 0x04), (26, 1)] {
        let mut b = a.clone();
        b[at] = bits;
        assert_eq!(
            ActuatorFrame::from_wire(&resealed(b)).unwrap_err(),
            WireError::Reserved(at),
            "byte {at}"
        );
    }
}

#[test]
fn sequence_numbers_must_advance_and_gaps_are_counted() {
    let mut c = SequenceCheck::new();
    assert_eq!(c.accept(7), Ok(0));
    assert_eq!(c.accept(8), Ok(0));
    assert_eq!(c.accept(8), Err(WireError::Sequence { last: 8, got: 8 }));
    assert_eq!(c.accept(5), Err(WireError::Sequence { last: 8, got: 5 }));
    assert_eq!(c.accept(12), Ok(3));
    assert_eq!(c.lost(), 3);
    let mut w = SequenceCheck::new();
    assert_eq!(w.accept(u32::MAX), Ok(0));
    assert_eq!(w.accept(1), Ok(1), "wraps");
    assert_eq!(c.last(), Some(12));
}

#[test]
fn a_step_of_up_to_half_the_range_is_ahead_and_more_is_behind() {
    let mut ahead = SequenceCheck::new();
    assert_eq!(ahead.accept(0), Ok(0));
    assert_eq!(ahead.accept(u32::MAX / 2), Ok(u32::MAX / 2 - 1));
    let mut behind = SequenceCheck::new();
    assert_eq!(behind.accept(0), Ok(0));
    assert_eq!(
        behind.accept(u32::MAX / 2 + 1),
        Err(WireError::Sequence {
            last: 0,
            got: u32::MAX / 2 + 1
        })
    );
}

#[test]
fn sealing_writes_the_crc_of_all_but_the_last_four_bytes() {
    // CRC-32/ISO-HDLC's published check value: 0xcbf43926 for "123456789".
    let mut frame = *b"123456789\0\0\0\0";
    seal(&mut frame);
    assert_eq!(frame[9..], 0xcbf4_3926u32.to_le_bytes());
    // Four bytes are all CRC, of nothing (0); fewer are left alone.
    let mut four = [1u8, 2, 3, 4];
    seal(&mut four);
    assert_eq!(four, [0; 4]);
    let mut three = [1u8, 2, 3];
    seal(&mut three);
    assert_eq!(three, [1, 2, 3]);
}

#[test]
fn a_read_past_the_end_gives_zeros_and_is_remembered() {
    let b = [1u8, 2, 3];
    let mut r = Reader::new(&b, 0);
    assert_eq!(r.u16(), 0x0201);
    assert!(!r.overrun());
    assert_eq!(r.u16(), 0, "one byte left: zeros");
    assert!(r.overrun());
    // The position still advances, so a check of the length read sees it too.
    assert_eq!(r.position(), 4);
    assert_eq!(r.between(0), &[] as &[u8]);
    let mut s = Reader::new(&b, 1);
    assert_eq!(s.slice(2), &[2, 3]);
    assert!(!s.overrun());
    assert_eq!(s.slice(1), &[] as &[u8]);
    assert!(s.overrun());
}

#[test]
fn the_reasons_read_as_sentences() {
    let e = WireError::Sequence { last: 8, got: 5 };
    assert_eq!(
        e.to_string(),
        "sequence number 5 does not follow 8 (repeated, old or out of order)"
    );
    let e = WireError::Length {
        expected: 132,
        got: 131,
    };
    assert_eq!(e.to_string(), "the frame is 131 bytes, its layout 132");
}

#[test]
fn the_digest_is_fnv1a_of_the_crcs_and_order_matters() {
    let mut d = FrameDigest::new();
    d.add(b"a");
    // FNV-1a 64 of "a", the published test vector.
    assert_eq!(d.value(), 0xaf63_dc4c_8601_ec8c);
    // A frame counts by its CRC, its last four bytes, whatever comes before them: FNV-1a 64
    // of "foob" as a separate implementation of the published algorithm gives it (the same
    // one gives the published 0x85944171f73967e8 for "foobar").
    let (mut frame, mut crc) = (FrameDigest::new(), FrameDigest::new());
    frame.add(b"any frame's bytes, then foob");
    crc.add(b"foob");
    assert_eq!(frame.value(), crc.value());
    assert_eq!(crc.value(), 0xdd12_0e79_0c25_12af);
    let (mut ab, mut ba) = (FrameDigest::new(), FrameDigest::new());
    ab.add(b"x");
    ab.add(b"y");
    ba.add(b"y");
    ba.add(b"x");
    assert_ne!(ab.value(), ba.value());
}

#[test]
fn a_change_to_any_byte_of_a_frame_changes_the_digest() {
    let frame = SensorFrame {
        seq: 7,
        ..SensorFrame::default()
    };
    let wire = frame.to_wire();
    let digest = |w: &[u8]| {
        let mut d = FrameDigest::new();
        d.add(w);
        d.value()
    };
    let original = digest(&wire);
    for i in 0..SENSOR_WIRE_LEN - 4 {
        for flip in [0x01u8, 0x80, 0xff] {
            let mut w = wire;
            w[i] ^= flip;
            seal(&mut w);
            assert_ne!(digest(&w), original, "byte {i} ^ {flip:#04x}");
        }
    }
}
