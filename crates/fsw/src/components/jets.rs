//! Jet health: each jet's efficiency (the thrust it gives over the thrust the allocation counts
//! on) from the base's acceleration residual, one single-jet hypothesis per jet.
//!
//! The estimator reports the force and torque nobody commanded, `r` (table frame, averaged over
//! 1 s: the momentum its vision corrections add per second). A jet giving η of the thrust
//! counted on adds `(η − 1) φᵢ` to it, `φᵢ` being what the allocation counted on from that jet,
//! averaged the same way. For each jet, the least-squares fit of `r` on `φᵢ` over a fading
//! window, a constant taken out (a table tilt, the air film's drag), gives `δᵢ = η − 1` and the
//! share of `r`'s variation that jet alone explains. The jet explaining most, if it fired enough
//! in the window to tell, is the suspect: FDIR judges it weak if its efficiency is low but not
//! zero (a jet at zero is a stuck-shut valve, the thruster-anomaly monitor's case).
//!
//! Torque enters in force units, divided by the jets' moment arm, so that the fit weighs a jet's
//! torque as much as its force: two parallel jets on opposite edges push the same way and turn
//! the base opposite ways, and only the torque tells them apart.

use crate::base::hw::THRUSTER_COUNT;
use crate::components::thrusters::ThrusterGeometry;

/// Averaging time of the regressors (s): the estimator's unmodelled-acceleration average.
pub const REGRESSOR_TIME: f64 = 1.0;
/// Fading time of the fit's sums (s): long enough to see a jet's duty change over a manoeuvre.
pub const WINDOW: f64 = 4.0;
/// Least spread of a jet's counted contribution over the window for it to be judged (N): below
/// it a jet's efficiency cannot be told from the constant.
pub const MIN_EXCITATION: f64 = 0.05;
/// Time after a start before anything is judged (s): two of the residual's averaging times.
pub const SETTLE_TIME: f64 = 2.0 * REGRESSOR_TIME;
/// Least share of the residual's variation a jet must explain to be the suspect (1).
pub const MIN_EXPLAINED: f64 = 0.6;

/// The jet that best explains the residual.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JetSuspect {
    /// Thruster index.
    pub thruster: u8,
    /// Its estimated efficiency, thrust given over thrust counted on (1).
    pub efficiency: f64,
    /// Share of the residual's variation over the window it explains (1).
    pub explained: f64,
}

/// The fading least-squares sums, one hypothesis per jet.
#[derive(Clone, Copy, Debug)]
pub struct JetHealth {
    /// Each jet's counted contribution, averaged over [`REGRESSOR_TIME`] (N, N, N·m / arm).
    regressor: [[f64; 3]; THRUSTER_COUNT],
    /// Moment arm the torque is divided by (m).
    arm: f64,
    /// Σ weights.
    w: f64,
    /// Σ r.
    sy: [f64; 3],
    /// Σ r·r.
    syy: f64,
    /// Σ φᵢ.
    si: [[f64; 3]; THRUSTER_COUNT],
    /// Σ φᵢ·φᵢ.
    sii: [f64; THRUSTER_COUNT],
    /// Σ φᵢ·r.
    siy: [f64; THRUSTER_COUNT],
    /// Time since the sums started (s).
    age: f64,
}

impl JetHealth {
    /// Empty sums; torque divided by `arm` (m, > 0; the jets' mean moment arm when not).
    pub fn new(geometry: &ThrusterGeometry) -> Self {
        let mut arm = 0.0;
        for i in 0..THRUSTER_COUNT {
            let b = geometry.column(i);
            let f = libm::hypot(b.fx, b.fy);
            if f > 0.0 {
                arm += libm::fabs(b.tz) / f / THRUSTER_COUNT as f64;
            }
        }
        Self {
            regressor: [[0.0; 3]; THRUSTER_COUNT],
            arm: if arm > 1e-3 { arm } else { 1.0 },
            w: 0.0,
            sy: [0.0; 3],
            syy: 0.0,
            si: [[0.0; 3]; THRUSTER_COUNT],
            sii: [0.0; THRUSTER_COUNT],
            siy: [0.0; THRUSTER_COUNT],
            age: 0.0,
        }
    }

    /// Jet `i`'s counted contribution, averaged over [`REGRESSOR_TIME`] (N, N, N·m / arm).
    pub fn regressor(&self, i: usize) -> [f64; 3] {
        self.regressor[i.min(THRUSTER_COUNT - 1)]
    }

    /// Jet `i` is now counted at `efficiency` of what it was (1): its averaged contribution
    /// scaled to match, and the window forgotten. The residual's own average still holds the
    /// thrust missed before, so nothing is judged until it has passed.
    pub fn derated(&mut self, i: usize, efficiency: f64) {
        if let Some(phi) = self.regressor.get_mut(i) {
            for v in phi.iter_mut() {
                *v *= efficiency;
            }
        }
        self.restart();
    }

    /// Forgets the window (after the allocation changed what it counts on).
    pub fn restart(&mut self) {
        self.age = 0.0;
        self.w = 0.0;
        self.sy = [0.0; 3];
        self.syy = 0.0;
        self.si = [[0.0; 3]; THRUSTER_COUNT];
        self.sii = [0.0; THRUSTER_COUNT];
        self.siy = [0.0; THRUSTER_COUNT];
    }

    /// One control cycle of `dt` (s): `flow[i]`, the share of the cycle jet `i` was counted on
    /// to flow (1), its full-thrust wrench in `geometry` (base frame), the base heading (rad),
    /// and the residual the estimator reports for that cycle, `[F_x, F_y, τ]` (N, N, N·m, table
    /// frame). A non-finite input leaves the sums as they were.
    pub fn step(
        &mut self,
        geometry: &ThrusterGeometry,
        flow: &[f64; THRUSTER_COUNT],
        heading: f64,
        residual: [f64; 3],
        dt: f64,
    ) {
        let y = [residual[0], residual[1], residual[2] / self.arm];
        if !(y.iter().all(|v| v.is_finite()) && heading.is_finite() && dt > 0.0) {
            return;
        }
        let (s, c) = (libm::sin(heading), libm::cos(heading));
        let alpha = (dt / REGRESSOR_TIME).min(1.0);
        let fade = 1.0 - (dt / WINDOW).min(1.0);
        self.age += dt;
        self.w = fade * self.w + 1.0;
        for (sy, yk) in self.sy.iter_mut().zip(y) {
            *sy = fade * *sy + yk;
        }
        self.syy = fade * self.syy + dot(&y, &y);
        for (i, &u) in flow.iter().enumerate() {
            let b = geometry.column(i);
            let u = if u.is_finite() { u } else { 0.0 };
            let now = [
                (c * b.fx - s * b.fy) * u,
                (s * b.fx + c * b.fy) * u,
                b.tz / self.arm * u,
            ];
            for (p, n) in self.regressor[i].iter_mut().zip(now) {
                *p += alpha * (n - *p);
            }
            let phi = self.regressor[i];
            for (si, pk) in self.si[i].iter_mut().zip(phi) {
                *si = fade * *si + pk;
            }
            self.sii[i] = fade * self.sii[i] + dot(&phi, &phi);
            self.siy[i] = fade * self.siy[i] + dot(&phi, &y);
        }
    }

    /// The jet whose single-jet fit explains most of the residual's variation, if one fired
    /// enough in the window to be judged and explains at least [`MIN_EXPLAINED`] of it; nothing
    /// for the first [`SETTLE_TIME`] after a start.
    pub fn suspect(&self) -> Option<JetSuspect> {
        if self.age < SETTLE_TIME {
            return None;
        }
        let var_y = self.syy - dot(&self.sy, &self.sy) / self.w;
        if var_y.partial_cmp(&0.0) != Some(core::cmp::Ordering::Greater) {
            return None;
        }
        let mut best: Option<JetSuspect> = None;
        for i in 0..THRUSTER_COUNT {
            let var_i = self.sii[i] - dot(&self.si[i], &self.si[i]) / self.w;
            let cov = self.siy[i] - dot(&self.si[i], &self.sy) / self.w;
            if var_i < MIN_EXCITATION * MIN_EXCITATION * self.w {
                continue;
            }
            let explained = cov * cov / (var_i * var_y);
            if explained >= MIN_EXPLAINED && best.is_none_or(|b| explained > b.explained) {
                best = Some(JetSuspect {
                    thruster: i as u8,
                    efficiency: 1.0 + cov / var_i,
                    explained,
                });
            }
        }
        best
    }
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[cfg(test)]
mod tests;
