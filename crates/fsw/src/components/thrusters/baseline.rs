//! The pseudo-inverse + PWM allocation the pattern search is compared with.

use super::*;

/// Why the baseline could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BaselineError {
    /// Some jet has no antiparallel partner on the same line of action.
    Unpaired(u8),
    /// B Bᵀ is singular.
    Singular,
}

impl core::fmt::Display for BaselineError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            BaselineError::Unpaired(k) => write!(
                f,
                "jet {k} has no antiparallel partner on the same line of action"
            ),
            BaselineError::Singular => write!(f, "B·Bᵀ of the jets is singular"),
        }
    }
}

impl core::error::Error for BaselineError {}

/// Pseudo-inverse-plus-PWM allocation, the comparison baseline.
///
/// PWM frame: `F = S·⌈2·min_on / S⌉` slots (the control cycle when the minimum on-time is at most
/// half of it, else whole cycles spanning twice the minimum on-time). At each frame start the
/// duties of the current demand set pulse lengths `nᵢ = round(dutyᵢ · F)` from the frame start,
/// with `0 < nᵢ < min_on` rounded to 0 or `min_on` (whichever is nearer), so every pulse honours
/// the minimum on-time.
#[derive(Clone, Debug)]
pub struct PinvPwm<const S: usize> {
    /// B⁺ = Bᵀ (B Bᵀ)⁻¹, 8×3 (duty per unit wrench component).
    pinv: [[f64; 3]; THRUSTER_COUNT],
    /// Partner of each jet (its antiparallel twin).
    partner: [u8; THRUSTER_COUNT],
    min_on: u16,
    frame: u16,
    pos: u16,
    pulse: [u16; THRUSTER_COUNT],
}

impl<const S: usize> PinvPwm<S> {
    /// Builds the pseudo-inverse and pairs each jet with its antiparallel twin.
    pub fn new(g: &ThrusterGeometry, min_on_slots: u8) -> Result<Self, BaselineError> {
        let inv = inv3(&g.gram()).ok_or(BaselineError::Singular)?;
        let mut pinv = [[0.0; 3]; THRUSTER_COUNT];
        for (i, row) in pinv.iter_mut().enumerate() {
            let b = g.column(i);
            let v = [b.fx, b.fy, b.tz];
            for (c, out) in row.iter_mut().enumerate() {
                *out = (0..3).map(|k| v[k] * inv[k][c]).sum();
            }
        }
        let mut partner = [0u8; THRUSTER_COUNT];
        for (i, pi) in partner.iter_mut().enumerate() {
            let bi = g.column(i);
            let j = (0..THRUSTER_COUNT).find(|&j| {
                let s = bi + g.column(j);
                j != i && libm::fabs(s.fx) + libm::fabs(s.fy) + libm::fabs(s.tz) < 1e-9
            });
            *pi = j.ok_or(BaselineError::Unpaired(i as u8))? as u8;
        }
        let min_on = u16::from(min_on_slots.max(1));
        let s = S.max(1) as u16;
        let frame = s * (2 * min_on).div_ceil(s);
        Ok(Self {
            pinv,
            partner,
            min_on,
            frame,
            pos: 0,
            pulse: [0; THRUSTER_COUNT],
        })
    }

    /// The PWM frame (slots).
    pub fn frame_slots(&self) -> u16 {
        self.frame
    }

    /// Non-negative duties (0–1) for `demand`: `u = B⁺ D`, pairs netted onto one jet, scaled
    /// together into [0, 1].
    pub fn duties(&self, demand: Wrench) -> [f64; THRUSTER_COUNT] {
        let d = [demand.fx, demand.fy, demand.tz];
        let mut u = [0.0; THRUSTER_COUNT];
        for (i, ui) in u.iter_mut().enumerate() {
            *ui = (0..3).map(|k| self.pinv[i][k] * d[k]).sum();
        }
        let mut duty = [0.0; THRUSTER_COUNT];
        for i in 0..THRUSTER_COUNT {
            let net = u[i] - u[usize::from(self.partner[i])];
            duty[i] = if net > 0.0 { net } else { 0.0 };
        }
        let peak = duty.iter().fold(0.0f64, |a, v| a.max(*v));
        if peak > 1.0 {
            for v in duty.iter_mut() {
                *v /= peak;
            }
        }
        duty
    }

    /// One cycle's slots; a new PWM frame starts whenever the previous one has ended.
    pub fn plan(&mut self, demand: Wrench) -> ValveSchedule<S> {
        let demand = if demand.is_finite() {
            demand
        } else {
            Wrench::ZERO
        };
        let mut out = ValveSchedule::SHUT;
        for slot in out.slots.iter_mut() {
            if self.pos == 0 {
                let duty = self.duties(demand);
                for (n, d) in self.pulse.iter_mut().zip(duty) {
                    let x = d * f64::from(self.frame);
                    let mut k = libm::round(x) as u16;
                    if k > 0 && k < self.min_on {
                        k = if x >= 0.5 * f64::from(self.min_on) {
                            self.min_on
                        } else {
                            0
                        };
                    }
                    *n = k.min(self.frame);
                }
            }
            for (i, n) in self.pulse.iter().enumerate() {
                if self.pos < *n {
                    *slot |= 1 << i;
                }
            }
            self.pos = (self.pos + 1) % self.frame;
        }
        out
    }
}
