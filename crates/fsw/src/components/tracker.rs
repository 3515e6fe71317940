//! The object tracker: free objects that vision reports, each followed by a fixed-gain α-β
//! filter on its pose whose measurements are carried forward from the instant their image was
//! taken to now (the packet arrives tens of milliseconds late).
//!
//! Fast group: [`ObjectTracker::predict`] every cycle, [`ObjectTracker::update`] when a new
//! vision packet has arrived; the output is [`Tracks`].

use dynamics::{Vector2, rotate_by, wrap_angle};

use crate::base::hw::{MAX_VISION_OBJECTS, Pose2, VisionPacket};
use crate::base::time::Instant;
use crate::components::segment::{Ref3, Vector3};

/// α-β gains per vision packet: position and velocity.
const ALPHA: f64 = 0.2;
const BETA: f64 = 0.01;

/// Vision's nominal rate, for the interval before two packets have been seen (s).
const NOMINAL_PERIOD: f64 = 1.0 / 30.0;

/// One tracked object.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Track {
    /// Vision id of the object.
    pub id: u8,
    /// Pose now (m, m, rad).
    pub pose: Pose2,
    /// Velocity [vx, vy (m/s), ω (rad/s)].
    pub velocity: [f64; 3],
    /// When the last image that saw it was taken.
    pub seen: Instant,
}

impl Track {
    /// Where a point fixed in the object's frame (m) is now, table frame.
    pub fn point(&self, local: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(self.pose.x, self.pose.y) + rotate_by(self.pose.theta, local)
    }

    /// The motion of a point fixed in the object (m, object frame) as the track has it now:
    /// position, velocity v + ω × r and the centripetal acceleration −ω² r; θ is the object's
    /// heading and rate.
    pub fn point_motion(&self, local: &Vector2<f64>) -> Ref3 {
        let r = rotate_by(self.pose.theta, local);
        let w = self.velocity[2];
        Ref3 {
            p: Vector3::new(self.pose.x + r.x, self.pose.y + r.y, self.pose.theta),
            v: Vector3::new(self.velocity[0] - w * r.y, self.velocity[1] + w * r.x, w),
            a: Vector3::new(-w * w * r.x, -w * w * r.y, 0.0),
        }
    }

    fn predict(&mut self, dt: f64) {
        self.pose.x += self.velocity[0] * dt;
        self.pose.y += self.velocity[1] * dt;
        self.pose.theta += self.velocity[2] * dt;
    }

    /// Folds in a sighting taken `age` s ago, `period` s after the previous packet.
    fn update(&mut self, z: Pose2, stamp: Instant, age: f64, period: f64) {
        let v = self.velocity;
        // Where the object was when the image was taken, by the track.
        let then = [
            self.pose.x - v[0] * age,
            self.pose.y - v[1] * age,
            self.pose.theta - v[2] * age,
        ];
        let e = [z.x - then[0], z.y - then[1], wrap_angle(z.theta - then[2])];
        self.pose.x += ALPHA * e[0];
        self.pose.y += ALPHA * e[1];
        self.pose.theta += ALPHA * e[2];
        for (vi, ei) in self.velocity.iter_mut().zip(e) {
            *vi += BETA * ei / period;
        }
        self.seen = stamp;
    }
}

/// Every object tracked, by slot (the first object seen takes slot 0).
pub type Tracks = [Option<Track>; MAX_VISION_OBJECTS];

/// The tracker.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObjectTracker {
    tracks: Tracks,
    /// Image time of the previous packet.
    last_stamp: Option<Instant>,
}

impl ObjectTracker {
    /// Tracking nothing.
    pub const fn new() -> Self {
        Self {
            tracks: [None; MAX_VISION_OBJECTS],
            last_stamp: None,
        }
    }

    /// The tracks as they stand.
    pub fn tracks(&self) -> &Tracks {
        &self.tracks
    }

    /// Carries every track forward by `dt` s on its velocity.
    pub fn predict(&mut self, dt: f64) {
        for t in self.tracks.iter_mut().flatten() {
            t.predict(dt);
        }
    }

    /// Folds in a newly arrived packet at `now`: a known id updates its track, a new one takes
    /// a free slot (starting at rest), one with no free slot is ignored.
    pub fn update(&mut self, packet: &VisionPacket, now: Instant) {
        let age = now.seconds_since(packet.stamp).max(0.0);
        let period = match self.last_stamp {
            Some(t0) if packet.stamp > t0 => packet.stamp.seconds_since(t0),
            _ => NOMINAL_PERIOD,
        };
        self.last_stamp = Some(packet.stamp);
        for seen in packet.objects.iter().flatten() {
            let slot = self
                .tracks
                .iter()
                .position(|t| t.is_some_and(|t| t.id == seen.id))
                .or_else(|| self.tracks.iter().position(|t| t.is_none()));
            let Some(k) = slot else { continue };
            match &mut self.tracks[k] {
                Some(t) => t.update(seen.pose, packet.stamp, age, period),
                empty => {
                    *empty = Some(Track {
                        id: seen.id,
                        pose: seen.pose,
                        velocity: [0.0; 3],
                        seen: packet.stamp,
                    })
                }
            }
        }
    }

    /// Whether any object was seen within `timeout` s of `now`.
    pub fn any_fresh(&self, now: Instant, timeout: f64) -> bool {
        self.tracks
            .iter()
            .flatten()
            .any(|t| now.seconds_since(t.seen) <= timeout)
    }
}

#[cfg(test)]
mod tests {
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
}
