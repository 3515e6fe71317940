//! Planar vector algebra. ẑ×v = (−v_y, v_x); a×b = a_x b_y − a_y b_x (a scalar along ẑ).

use nalgebra::Vector2;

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
