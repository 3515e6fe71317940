//! The camera's noise as the filters see it: a fixed-gain α-β filter is tuned for the noise its
//! designer assumed, and a camera noisier than that passes straight through it. Each filter
//! that corrects on vision keeps a [`NoiseMonitor`] of its innovations and scales its gains by
//! what it finds, as a steady-state Kalman α-β filter would.
//!
//! For a constant-velocity model with white acceleration noise σ_w sampled every T through
//! measurement noise σ_v, the steady-state Kalman gains depend only on the tracking index
//! λ = σ_w T² / σ_v (Kalata 1984); for small gains α ≈ √(2λ) and β ≈ λ. A noise k times the
//! design's divides λ by k: α by √k, β by k ([`NoiseMonitor::scale`]).
//!
//! The innovation (measurement minus prediction) of a filter at its steady state has a
//! variance of σ_v² / (1 − α); the monitor averages the squared innovation per axis over
//! [`NOISE_TIME`] and compares it with what the design noise would give. It never raises a gain
//! above its design value (a lower noise than assumed, or a fault, is no reason to trust vision
//! more) and lowers it by at most [`MAX_RATIO`]. A single innovation counts at most
//! [`CLIP`]² times the variance measured so far, so that one late or wild sighting, a vision
//! dropout's end or a manoeuvre's model error moves the estimate of the noise little.

/// Averaging time of the innovations' mean square (s).
pub const NOISE_TIME: f64 = 5.0;

/// Largest ratio of the measured noise to the design noise the gains follow.
pub const MAX_RATIO: f64 = 3.0;

/// A single squared innovation counts at most `CLIP²` times the variance measured so far.
pub const CLIP: f64 = 4.0;

/// The running mean square of a filter's innovations on one quantity, against its design noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseMonitor {
    /// Innovation variance per axis at the design noise and gain: σ² / (1 − α).
    design: f64,
    /// Running mean square of one axis's innovation.
    mean_square: f64,
}

impl NoiseMonitor {
    /// A monitor for a measurement of design noise `sigma` (1σ per axis) corrected with the
    /// position gain `alpha` (0..1); it starts at the design noise.
    pub fn new(sigma: f64, alpha: f64) -> Self {
        let design = sigma * sigma / (1.0 - alpha.clamp(0.0, 0.99));
        Self {
            design,
            mean_square: design,
        }
    }

    /// Folds in one innovation on `axes` axes (e.g. x and y of a position), `period` s after
    /// the previous one. Non-finite innovations are ignored.
    pub fn update(&mut self, innovation: &[f64], period: f64) {
        if innovation.is_empty() || period.is_nan() || period <= 0.0 {
            return;
        }
        let cap = CLIP * CLIP * self.mean_square.max(self.design);
        let mut sum = 0.0;
        for e in innovation {
            if !e.is_finite() {
                return;
            }
            sum += (e * e).min(cap);
        }
        let sample = sum / innovation.len() as f64;
        let w = (period / NOISE_TIME).min(1.0);
        self.mean_square += w * (sample - self.mean_square);
    }

    /// The measured noise over the design noise, within 1..[`MAX_RATIO`].
    pub fn ratio(&self) -> f64 {
        let r = libm::sqrt(self.mean_square / self.design);
        if r.is_finite() {
            r.clamp(1.0, MAX_RATIO)
        } else {
            1.0
        }
    }

    /// The design gains `(alpha, beta)` scaled for the measured noise: α / √k, β / k.
    pub fn scale(&self, alpha: f64, beta: f64) -> (f64, f64) {
        let k = self.ratio();
        (alpha / libm::sqrt(k), beta / k)
    }
}

#[cfg(test)]
mod tests;
