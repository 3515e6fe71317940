//! Planar vector algebra. ẑ×v = (−v_y, v_x); a×b = a_x b_y − a_y b_x (a scalar along ẑ).

use nalgebra::{SVector, Vector2};

/// ẑ × v.
#[inline]
pub fn perp(v: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

/// a × b, the ẑ component.
#[inline]
pub fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// R(φ) v for (cos φ, sin φ).
#[inline]
pub fn rotate((c, s): (f64, f64), v: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// (sin x, cos x) from `libm` (musl's kernels, error below 1 ulp) on every target: the flight
/// build has no other, host and target then compute the same poses, and on the host it is
/// cheaper than the platform's routine (five calls per kinematics pass of the ARL robot).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// v rotated by the angle θ (rad): R(θ) v.
#[inline]
pub fn rotate_by(theta: f64, v: &Vector2<f64>) -> Vector2<f64> {
    let (s, c) = sin_cos(theta);
    rotate((c, s), v)
}

/// An angle (rad) brought into (−π, π]: the one convention of the project, so that a heading
/// error of exactly half a turn has one sign everywhere. Not finite in, NaN out.
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    let x = a % TAU;
    if x > PI {
        x - TAU
    } else if x <= -PI {
        x + TAU
    } else {
        x
    }
}

/// Where something should be, and how it should be moving, at one instant: position (or pose),
/// velocity and acceleration of `K` coordinates in SI units (m, rad and their rates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<const K: usize> {
    /// Position (m) or angle (rad).
    pub p: SVector<f64, K>,
    /// Velocity (m/s, rad/s).
    pub v: SVector<f64, K>,
    /// Acceleration (m/s², rad/s²).
    pub a: SVector<f64, K>,
}

impl<const K: usize> Reference<K> {
    /// Standing still at `p`.
    pub fn at_rest(p: SVector<f64, K>) -> Self {
        Self {
            p,
            v: SVector::zeros(),
            a: SVector::zeros(),
        }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.p
            .iter()
            .chain(self.v.iter())
            .chain(self.a.iter())
            .all(|x| x.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;

    #[test]
    fn wrap_is_half_open_at_minus_pi() {
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(3.0 * PI), PI);
        assert!((wrap_angle(-3.0 * PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(0.1 + 4.0 * PI) - 0.1).abs() < 1e-14);
        assert!((wrap_angle(-0.1 - 2.0 * PI) + 0.1).abs() < 1e-14);
        for k in -50..=50 {
            let a = 0.37 * f64::from(k);
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            // Same direction as the input.
            let (s0, c0) = sin_cos(a);
            let (s1, c1) = sin_cos(w);
            assert!((s0 - s1).abs() < 1e-12 && (c0 - c1).abs() < 1e-12, "{a}");
        }
        assert!(wrap_angle(f64::NAN).is_nan());
        assert!(wrap_angle(f64::INFINITY).is_nan());
    }

    #[test]
    fn rotate_by_is_the_rotation_matrix() {
        let v = Vector2::new(0.3, -1.2);
        let theta = 0.7_f64;
        let r = rotate_by(theta, &v);
        let m = nalgebra::Rotation2::new(theta) * v;
        assert!((r - m).norm() < 1e-15);
        assert!((rotate_by(-theta, &r) - v).norm() < 1e-15);
    }
}
