use super::*;
use crate::base::hw::ObjectSighting;
use crate::base::time::Duration;

/// A drifting, turning object seen at 30 Hz through 1 mm / 3 mrad noise, 33 ms late; the
/// fast group predicts at 250 Hz.
fn fly(latency: f64, noise: f64, seconds: f64) -> (ObjectTracker, [f64; 3], Pose2) {
    let v = [0.012, -0.008, 0.02];
    let p0 = Pose2 {
        x: 0.8,
        y: 0.4,
        theta: 0.3,
    };
    let truth = |t: f64| Pose2 {
        x: p0.x + v[0] * t,
        y: p0.y + v[1] * t,
        theta: p0.theta + v[2] * t,
    };
    // A deterministic pseudo-random sequence (xorshift) for the noise.
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut tr = ObjectTracker::new();
    let dt = 0.004;
    let mut seq = 0;
    let steps = (seconds / dt) as u32;
    let mut next_image = 0.0;
    let mut pending: heapless::Deque<(f64, VisionPacket), 8> = heapless::Deque::new();
    for k in 0..=steps {
        let t = f64::from(k) * dt;
        let now = Instant::EPOCH + Duration::from_secs_f64(t).unwrap();
        tr.predict(dt);
        while t + 1e-9 >= next_image {
            let z = truth(next_image);
            seq += 1;
            let packet = VisionPacket {
                seq,
                stamp: Instant::EPOCH + Duration::from_secs_f64(next_image).unwrap(),
                base: Some(Pose2::default()),
                objects: [
                    Some(ObjectSighting {
                        id: 7,
                        pose: Pose2 {
                            x: z.x + noise * rnd(),
                            y: z.y + noise * rnd(),
                            theta: z.theta + 3.0 * noise * rnd(),
                        },
                    }),
                    None,
                ],
            };
            let _ = pending.push_back((next_image + latency, packet));
            next_image += 1.0 / 30.0;
        }
        while pending.front().is_some_and(|(due, _)| *due <= t + 1e-9) {
            if let Some((_, p)) = pending.pop_front() {
                tr.update(&p, now);
            }
        }
    }
    (tr, v, truth(f64::from(steps) * dt))
}

#[test]
fn converges_on_a_drifting_object_with_its_latency_compensated() {
    let (tr, v, truth) = fly(0.033, 0.0, 30.0);
    let t = tr.tracks()[0].unwrap();
    assert_eq!(t.id, 7);
    // Noise-free: the pose carried forward from the image time matches the truth now.
    assert!(
        libm::hypot(t.pose.x - truth.x, t.pose.y - truth.y) < 1e-4,
        "{t:?}"
    );
    assert!((t.velocity[0] - v[0]).abs() < 1e-4 && (t.velocity[1] - v[1]).abs() < 1e-4);
    assert!((t.velocity[2] - v[2]).abs() < 1e-4);
    // The heading too: 33 ms late at 0.02 rad/s would be 0.7 mrad behind uncompensated.
    assert!((t.pose.theta - truth.theta).abs() < 1e-4, "{t:?}");
    assert!(tr.tracks()[1].is_none());
}

#[test]
fn latency_compensation_removes_the_lag() {
    // Without carrying the measurement forward, a 33 ms-late packet would put the track
    // 33 ms behind: 0.48 mm at 14.4 mm/s. With it, the error is far below that.
    let (tr, _, truth) = fly(0.033, 0.0, 30.0);
    let t = tr.tracks()[0].unwrap();
    let err = libm::hypot(t.pose.x - truth.x, t.pose.y - truth.y);
    assert!(err < 0.1 * 0.033 * libm::hypot(0.012, 0.008), "{err}");
}

#[test]
fn noise_is_filtered() {
    let (tr, v, truth) = fly(0.033, 0.001, 30.0);
    let t = tr.tracks()[0].unwrap();
    assert!(libm::hypot(t.pose.x - truth.x, t.pose.y - truth.y) < 1.5e-3);
    assert!(libm::hypot(t.velocity[0] - v[0], t.velocity[1] - v[1]) < 2e-3);
}

#[test]
fn slots_fill_in_order_and_extra_objects_are_ignored() {
    let mut tr = ObjectTracker::new();
    let sight = |id, x| {
        Some(ObjectSighting {
            id,
            pose: Pose2 {
                x,
                y: 0.0,
                theta: 0.0,
            },
        })
    };
    let p = |objects| VisionPacket {
        seq: 1,
        stamp: Instant::EPOCH,
        base: None,
        objects,
    };
    tr.update(&p([sight(4, 1.0), sight(9, 2.0)]), Instant::EPOCH);
    tr.update(&p([sight(5, 3.0), sight(9, 2.5)]), Instant::EPOCH);
    let ids: heapless::Vec<u8, 2> = tr.tracks().iter().flatten().map(|t| t.id).collect();
    assert_eq!(ids, [4, 9]);
    assert_eq!(tr.tracks()[1].unwrap().pose.x, 2.0 + ALPHA * 0.5);
    assert!(tr.any_fresh(Instant::EPOCH + Duration::from_millis(400), 0.5));
    assert!(!tr.any_fresh(Instant::EPOCH + Duration::from_millis(600), 0.5));
}

/// Before two packets have been seen, the velocity update takes vision's nominal 30 Hz
/// period: β e / (1/30 s).
#[test]
fn the_first_update_uses_the_nominal_period() {
    let mut tr = ObjectTracker::new();
    let packet = |x: f64, stamp: Instant| VisionPacket {
        seq: 1,
        stamp,
        base: None,
        objects: [
            Some(ObjectSighting {
                id: 2,
                pose: Pose2 {
                    x,
                    y: 0.0,
                    theta: 0.0,
                },
            }),
            None,
        ],
    };
    // The first packet starts the track (at rest) and its image time becomes the last.
    tr.update(&packet(1.0, Instant::EPOCH), Instant::EPOCH);
    // An image of the same instant: no interval to use, the nominal one.
    tr.update(&packet(1.003, Instant::EPOCH), Instant::EPOCH);
    let v0 = tr.tracks()[0].unwrap().velocity[0];
    assert!((v0 - BETA * 0.003 * 30.0).abs() < 1e-12, "{v0}");
    // 40 ms later: that interval.
    let later = Instant::EPOCH + Duration::from_millis(40);
    let x = tr.tracks()[0].unwrap().pose.x;
    tr.predict(0.04);
    tr.update(&packet(x + v0 * 0.04 + 0.002, later), later);
    let v = tr.tracks()[0].unwrap().velocity[0];
    assert!((v - v0 - BETA * 0.002 / 0.04).abs() < 1e-12, "{v}");
}

#[test]
fn point_motion_is_rigid_body_motion() {
    let t = Track {
        id: 0,
        pose: Pose2 {
            x: 1.0,
            y: 2.0,
            theta: 0.5,
        },
        velocity: [0.01, 0.02, 0.3],
        seen: Instant::EPOCH,
    };
    let local = Vector2::new(0.1, -0.05);
    let m = t.point_motion(&local);
    // Central difference of the point's position along the track's own motion.
    let h = 1e-5;
    let mut a = t;
    let mut b = t;
    a.predict(-h);
    b.predict(h);
    let v = (b.point(&local) - a.point(&local)) / (2.0 * h);
    assert!((v.x - m.v[0]).abs() < 1e-9 && (v.y - m.v[1]).abs() < 1e-9);
    let acc = (b.point(&local) + a.point(&local) - t.point(&local) * 2.0) / (h * h);
    assert!((acc.x - m.a[0]).abs() < 1e-4 && (acc.y - m.a[1]).abs() < 1e-4);
}
