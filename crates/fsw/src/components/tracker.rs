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
            let Some(track) = slot.and_then(|k| self.tracks.get_mut(k)) else {
                continue;
            };
            match track {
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
mod tests;
