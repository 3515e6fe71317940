//! Thruster allocation: a desired base wrench to eight on/off valves, modulated within the
//! control cycle.
//!
//! # Pattern search
//!
//! With eight valves there are only 256 patterns `p` (bit `i` = valve `i` open). Pattern `p`
//! produces the base-frame wrench `W(p) = Σ_{i∈p} Tᵢ (d̂ᵢ, rᵢ × d̂ᵢ)`, with thruster `i` at `rᵢ` (m)
//! pushing the base along the unit vector `d̂ᵢ` with thrust `Tᵢ` (N), and `r × d = r_x d_y − r_y d_x`.
//! Its cost against a demand `D = (F_x, F_y, τ)` is
//!
//! ```text
//! J(p) = w_F (|W_F(p) − D_F|²) + w_τ (W_τ(p) − D_τ)² + w_gas · n(p),   n(p) = open valves
//! ```
//!
//! All 256 `W(p)` and the demand-free part `c(p) = ‖W(p)‖²_Q + w_gas n(p)` are computed once at
//! initialisation, so a search is `J(p) = c(p) − 2 W(p)ᵀ Q D + ‖D‖²_Q`: three multiply-adds per
//! pattern.
//!
//! # Modulation within the cycle
//!
//! A control cycle (4 ms at 250 Hz) is split into `S` valve slots (1 ms each, the base tick). The
//! [`Modulator`] is a first-order sigma-delta on the wrench: at each slot it searches the patterns
//! against the demand plus the accumulated shortfall `e` (wrench × slots), then
//! `e ← e + D − W(p_s)`, clamped to what the thrusters can make on each axis so it cannot wind up
//! while saturated. The average of the slot patterns therefore follows the demand even when it is
//! far below one jet's thrust.
//!
//! Minimum on-time `h` (slots) is honoured exactly: a valve opened less than `h` slots ago must stay
//! open (the search only considers `p ⊇ forced`), and a candidate that newly opens valves is scored
//! for the whole commitment it makes (see [`PatternTable::best_committed`]), which keeps the
//! modulator from opening a jet and then fighting it with its twin.
//!
//! Real valves ([`ValveTiming`]) open late, hold a minimum time once open and close late, so a
//! commanded pulse of `L` slots flows `max(L − t_open, t_min) + t_close`. The modulator built with
//! [`Modulator::for_valves`] commands pulses of at least `t_min + t_open`, where the flow is
//! linear, `L + δ` with `δ = t_close − t_open`, and books δ at each rising edge, so its
//! bookkeeping matches the gas that flows. [`ValveModel`] mirrors the valves slot by slot and
//! predicts the thrust the base will actually feel (for the controller's momentum targets and
//! FDIR's expected acceleration).
//!
//! # Baseline
//!
//! [`PinvPwm`] is the textbook alternative used for comparison: duties `u = B⁺ D` from the
//! pseudo-inverse of the 3×8 thrust matrix, negative duties moved onto the opposing jet of each
//! antiparallel pair, scaled down together when any exceeds 1, then pulse-width modulated as
//! whole slots from the start of the cycle (rounded; pulses shorter than the minimum on-time are
//! rounded to 0 or to the minimum).

use core::ops::{Add, AddAssign, Mul, Sub};

use crate::base::hw::THRUSTER_COUNT;

/// Number of valve patterns.
pub const PATTERN_COUNT: usize = 1 << THRUSTER_COUNT;

/// A planar wrench on the base, in the base frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    /// Force along base x (N).
    pub fx: f64,
    /// Force along base y (N).
    pub fy: f64,
    /// Torque about z (N·m).
    pub tz: f64,
}

impl Wrench {
    /// Zero wrench.
    pub const ZERO: Wrench = Wrench {
        fx: 0.0,
        fy: 0.0,
        tz: 0.0,
    };

    /// A wrench from its components (N, N, N·m).
    pub const fn new(fx: f64, fy: f64, tz: f64) -> Self {
        Self { fx, fy, tz }
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.fx.is_finite() && self.fy.is_finite() && self.tz.is_finite()
    }
}

impl Add for Wrench {
    type Output = Wrench;
    fn add(self, o: Wrench) -> Wrench {
        Wrench::new(self.fx + o.fx, self.fy + o.fy, self.tz + o.tz)
    }
}

impl AddAssign for Wrench {
    fn add_assign(&mut self, o: Wrench) {
        *self = *self + o;
    }
}

impl Sub for Wrench {
    type Output = Wrench;
    fn sub(self, o: Wrench) -> Wrench {
        Wrench::new(self.fx - o.fx, self.fy - o.fy, self.tz - o.tz)
    }
}

impl Mul<f64> for Wrench {
    type Output = Wrench;
    fn mul(self, k: f64) -> Wrench {
        Wrench::new(self.fx * k, self.fy * k, self.tz * k)
    }
}

/// One gas jet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thruster {
    /// Position in the base frame (m).
    pub position: [f64; 2],
    /// Unit direction of the force on the base, base frame.
    pub direction: [f64; 2],
    /// Thrust when open (N).
    pub thrust: f64,
}

impl Thruster {
    /// The wrench this jet applies when open: `T (d̂, r × d̂)`.
    pub fn wrench(&self) -> Wrench {
        let [rx, ry] = self.position;
        let [dx, dy] = self.direction;
        Wrench::new(dx, dy, rx * dy - ry * dx) * self.thrust
    }
}

/// Why a thruster geometry was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GeometryError {
    /// A value is NaN or infinite (thruster index).
    NotFinite(u8),
    /// A direction is not a unit vector within 10⁻⁶ (thruster index).
    NotUnit(u8),
    /// A thrust is not positive (thruster index).
    NonPositiveThrust(u8),
    /// The jets cannot make every wrench direction (the thrust matrix has rank < 3).
    Uncontrollable,
}

impl core::fmt::Display for GeometryError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            GeometryError::NotFinite(k) => write!(f, "thruster {k} has a value that is not finite"),
            GeometryError::NotUnit(k) => {
                write!(f, "thruster {k}'s direction is not a unit vector")
            }
            GeometryError::NonPositiveThrust(k) => {
                write!(f, "thruster {k}'s thrust is not positive")
            }
            GeometryError::Uncontrollable => write!(
                f,
                "the jets cannot make every direction of base force and torque"
            ),
        }
    }
}

impl core::error::Error for GeometryError {}

/// Eight thrusters on the base.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThrusterGeometry {
    thrusters: [Thruster; THRUSTER_COUNT],
}

/// Determinant of a symmetric 3×3 matrix `[[a,b,c],[b,d,e],[c,e,f]]`.
fn det3(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Inverse of a 3×3 matrix by cofactors; `None` when (nearly) singular.
fn inv3(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let det = det3(m);
    let scale = m
        .iter()
        .flatten()
        .fold(0.0f64, |a, v| a.max(libm::fabs(*v)));
    // Written so that a NaN determinant also counts as singular.
    if libm::fabs(det).partial_cmp(&(1e-12 * scale * scale * scale))
        != Some(core::cmp::Ordering::Greater)
    {
        return None;
    }
    let c =
        |r0: usize, r1: usize, c0: usize, c1: usize| m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0];
    let adj = [
        [c(1, 2, 1, 2), -c(0, 2, 1, 2), c(0, 1, 1, 2)],
        [-c(1, 2, 0, 2), c(0, 2, 0, 2), -c(0, 1, 0, 2)],
        [c(1, 2, 0, 1), -c(0, 2, 0, 1), c(0, 1, 0, 1)],
    ];
    let mut inv = [[0.0; 3]; 3];
    for (r, row) in inv.iter_mut().enumerate() {
        for (k, v) in row.iter_mut().enumerate() {
            *v = adj[r][k] / det;
        }
    }
    Some(inv)
}

impl ThrusterGeometry {
    /// Validates a geometry: finite values, unit directions, positive thrust, rank-3 thrust matrix.
    pub fn new(thrusters: [Thruster; THRUSTER_COUNT]) -> Result<Self, GeometryError> {
        for (i, t) in thrusters.iter().enumerate() {
            let i = i as u8;
            let vals = [
                t.position[0],
                t.position[1],
                t.direction[0],
                t.direction[1],
                t.thrust,
            ];
            if vals.iter().any(|v| !v.is_finite()) {
                return Err(GeometryError::NotFinite(i));
            }
            let n = libm::sqrt(t.direction[0] * t.direction[0] + t.direction[1] * t.direction[1]);
            if libm::fabs(n - 1.0) > 1e-6 {
                return Err(GeometryError::NotUnit(i));
            }
            if t.thrust <= 0.0 {
                return Err(GeometryError::NonPositiveThrust(i));
            }
        }
        let g = Self { thrusters };
        if inv3(&g.gram()).is_none() {
            return Err(GeometryError::Uncontrollable);
        }
        Ok(g)
    }

    /// The testbed's layout (as in the robot description): four 90° pairs at the corners of the
    /// square inscribed in the base circle of radius `radius` (m), every jet of thrust `thrust`
    /// (N). Corner `c` at angle 90°·c carries jets 2c and 2c+1, pushing along the two square edges
    /// that meet there: jet 2c toward corner c+1 (counter-clockwise torque), jet 2c+1 toward corner
    /// c−1 (clockwise torque), moment arm `radius/√2`. Every edge holds an antiparallel pair on one
    /// line.
    pub fn square_pairs(radius: f64, thrust: f64) -> Result<Self, GeometryError> {
        let r = radius;
        // Corners counter-clockwise from (+r, 0).
        let corners = [[r, 0.0], [0.0, r], [-r, 0.0], [0.0, -r]];
        let mut t = [Thruster {
            position: [0.0; 2],
            direction: [1.0, 0.0],
            thrust,
        }; THRUSTER_COUNT];
        for c in 0..4 {
            let p = corners[c];
            let next = corners[(c + 1) % 4];
            let prev = corners[(c + 3) % 4];
            let unit = |q: [f64; 2]| {
                let d = [q[0] - p[0], q[1] - p[1]];
                let n = libm::sqrt(d[0] * d[0] + d[1] * d[1]);
                [d[0] / n, d[1] / n]
            };
            t[2 * c] = Thruster {
                position: p,
                direction: unit(next),
                thrust,
            };
            t[2 * c + 1] = Thruster {
                position: p,
                direction: unit(prev),
                thrust,
            };
        }
        Self::new(t)
    }

    /// The thrusters.
    pub fn thrusters(&self) -> &[Thruster; THRUSTER_COUNT] {
        &self.thrusters
    }

    /// The same layout with jet `i`'s thrust scaled by `efficiency` (1): what a weak jet gives,
    /// for the allocation to count on. `None` if `i` is no jet, the efficiency is not in (0, 1]
    /// or the jets could no longer make every wrench.
    pub fn derated(&self, i: usize, efficiency: f64) -> Option<Self> {
        if i >= THRUSTER_COUNT || !(efficiency > 0.0 && efficiency <= 1.0) {
            return None;
        }
        let mut t = self.thrusters;
        t[i].thrust *= efficiency;
        Self::new(t).ok()
    }

    /// Column `i` of the thrust matrix B (3×8): the wrench of jet `i` at full thrust.
    pub fn column(&self, i: usize) -> Wrench {
        self.thrusters[i].wrench()
    }

    /// The wrench of pattern `p`, summed from the jets: `W(p) = Σ_{i∈p} bᵢ`.
    pub fn pattern_wrench(&self, p: u8) -> Wrench {
        let mut w = Wrench::ZERO;
        for i in 0..THRUSTER_COUNT {
            if p & (1 << i) != 0 {
                w += self.column(i);
            }
        }
        w
    }

    /// B Bᵀ (3×3).
    fn gram(&self) -> [[f64; 3]; 3] {
        let mut g = [[0.0; 3]; 3];
        for i in 0..THRUSTER_COUNT {
            let b = self.column(i);
            let v = [b.fx, b.fy, b.tz];
            for r in 0..3 {
                for c in 0..3 {
                    g[r][c] += v[r] * v[c];
                }
            }
        }
        g
    }
}

/// Weights of the allocation cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AllocWeights {
    /// On squared force error (N⁻²).
    pub force: f64,
    /// On squared torque error ((N·m)⁻²).
    pub torque: f64,
    /// Per open valve (cost units).
    pub gas: f64,
}

impl AllocWeights {
    /// Defaults: torque error weighted by 1/(0.177 m)², the testbed's jet moment arm, so 1 N of
    /// force error costs as much as the torque of one jet; 1 per open valve. The sigma-delta feeds
    /// any shortfall back, so the gas weight acts mostly as a dead band: raising it trades
    /// accuracy for gas (the comparison test sweeps it).
    pub const DEFAULT: AllocWeights = AllocWeights {
        force: 1.0,
        torque: 32.0,
        gas: 1.0,
    };

    /// The weighted squared norm `‖w‖²_Q = w_F (F_x² + F_y²) + w_τ τ²`.
    pub fn norm2(&self, w: Wrench) -> f64 {
        self.force * (w.fx * w.fx + w.fy * w.fy) + self.torque * w.tz * w.tz
    }
}

/// The best pattern found and its cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Choice {
    /// Valve pattern (bit `i` = valve `i` open).
    pub pattern: u8,
    /// Its cost `J(p)`.
    pub cost: f64,
}

/// `n(p)`, the valves a pattern opens, as a real: a table, because a Cortex-M7 has no
/// population-count instruction and the allocation search weighs gas for up to 1 024 candidate
/// patterns per fast cycle.
const OPEN_VALVES: [f64; PATTERN_COUNT] = {
    let mut t = [0.0; PATTERN_COUNT];
    let mut p = 0;
    while p < PATTERN_COUNT {
        t[p] = (p as u8).count_ones() as f64;
        p += 1;
    }
    t
};

/// One pattern's wrench and demand-free cost, side by side: the search reads both for every
/// candidate, and 32 bytes make its index a shift.
#[derive(Clone, Copy, Debug)]
struct PatternEntry {
    wrench: Wrench,
    /// `c(p) = ‖W(p)‖²_Q + w_gas n(p)`.
    base_cost: f64,
}

/// The 256 pattern wrenches and demand-free costs, computed once.
#[derive(Clone, Debug)]
pub struct PatternTable {
    entries: [PatternEntry; PATTERN_COUNT],
    weights: AllocWeights,
    /// Largest |component| any pattern reaches, per axis (N, N, N·m).
    reach: Wrench,
    /// `max_p |c(p)| + max_p ‖W(p)‖²_Q`: the scale of a cost's rounding error; `None` when the
    /// weights or a pattern rule out the pruned search (a weight negative or not finite).
    cost_scale: Option<f64>,
}

/// Every pattern in order of the valves it opens, then of its number: the pruned search meets
/// the patterns that spend the least gas first.
const BY_VALVES: [u8; PATTERN_COUNT] = {
    let mut t = [0u8; PATTERN_COUNT];
    let mut k = 0;
    let mut n = 0;
    while n <= THRUSTER_COUNT {
        let mut p = 0;
        while p < PATTERN_COUNT {
            if (p as u8).count_ones() as usize == n {
                t[k] = p as u8;
                k += 1;
            }
            p += 1;
        }
        n += 1;
    }
    t
};

/// Where the patterns of `n` open valves start in [`BY_VALVES`], for `n` = 0 to 8, and its end.
const VALVES_START: [usize; THRUSTER_COUNT + 2] = {
    let mut t = [0usize; THRUSTER_COUNT + 2];
    let mut n = 0;
    while n <= THRUSTER_COUNT {
        let mut count = 0;
        let mut p = 0;
        while p < PATTERN_COUNT {
            if (p as u8).count_ones() as usize == n {
                count += 1;
            }
            p += 1;
        }
        t[n + 1] = t[n] + count;
        n += 1;
    }
    t
};

/// Relative allowance for the rounding of a computed cost and of its bound, far above the few
/// units in the last place either carries, so that the pruned search drops only patterns that
/// cannot win.
const PRUNE_MARGIN: f64 = 1e-12;

impl PatternTable {
    /// Precomputes every pattern's wrench and demand-free cost.
    pub fn new(g: &ThrusterGeometry, weights: AllocWeights) -> Self {
        let mut entries = [PatternEntry {
            wrench: Wrench::ZERO,
            base_cost: 0.0,
        }; PATTERN_COUNT];
        let mut reach = Wrench::ZERO;
        let (mut max_cost, mut max_norm) = (0.0f64, 0.0f64);
        for p in 0..PATTERN_COUNT {
            let w = g.pattern_wrench(p as u8);
            entries[p] = PatternEntry {
                wrench: w,
                base_cost: weights.norm2(w) + weights.gas * OPEN_VALVES[p],
            };
            reach.fx = reach.fx.max(libm::fabs(w.fx));
            reach.fy = reach.fy.max(libm::fabs(w.fy));
            reach.tz = reach.tz.max(libm::fabs(w.tz));
            max_cost = max_cost.max(libm::fabs(entries[p].base_cost));
            max_norm = max_norm.max(weights.norm2(w));
        }
        let cost_scale = max_cost + max_norm;
        let prunable = weights.force >= 0.0
            && weights.torque >= 0.0
            && weights.gas > 0.0
            && cost_scale.is_finite()
            && weights.gas.is_finite();
        Self {
            entries,
            weights,
            reach,
            cost_scale: prunable.then_some(cost_scale),
        }
    }

    /// The weights in use.
    pub fn weights(&self) -> &AllocWeights {
        &self.weights
    }

    /// Pattern `p`'s wrench.
    pub fn wrench(&self, p: u8) -> Wrench {
        self.entries[usize::from(p)].wrench
    }

    /// Largest |component| any pattern reaches, per axis.
    pub fn reach(&self) -> Wrench {
        self.reach
    }

    /// `J(p)` against `demand`, from the precomputed terms.
    pub fn cost(&self, p: u8, demand: Wrench) -> f64 {
        let PatternEntry {
            wrench: w,
            base_cost,
        } = self.entries[usize::from(p)];
        let q = &self.weights;
        let cross = q.force * (w.fx * demand.fx + w.fy * demand.fy) + q.torque * w.tz * demand.tz;
        base_cost - 2.0 * cross + q.norm2(demand)
    }

    /// The cheapest of all 256 patterns (lowest pattern number on a tie).
    pub fn best(&self, demand: Wrench) -> Choice {
        self.best_with(demand, 0, 0)
    }

    /// The cheapest pattern that has every valve of `must_on` open and every valve of `must_off`
    /// shut (lowest pattern number on a tie). A conflicting request (`must_on & must_off ≠ 0`)
    /// honours `must_on`.
    pub fn best_with(&self, demand: Wrench, must_on: u8, must_off: u8) -> Choice {
        self.best_in(demand, must_on, !(must_on | must_off), 0.0)
    }

    /// The cheapest `p = base ∪ s` over the subsets `s` of `free` (disjoint from `base`), lowest
    /// pattern number on a tie. Enumerates only those `2^|free|` patterns, with the precomputed
    /// form `J = c(p) − 2 W(p)ᵀ Q D + ‖D‖²_Q + gas_adjust · n(p)` (`gas_adjust` shifts the gas
    /// weight from the table's).
    ///
    /// Since `J(p) = ‖W(p) − D‖²_Q + (w_gas + gas_adjust) n(p) ≥ (w_gas + gas_adjust) n(p)`,
    /// no pattern of `n` open valves beats a pattern found of cost `J*` once
    /// `(w_gas + gas_adjust) n > J*`: the search takes the patterns by open valves
    /// ([`BY_VALVES`]) and stops at the first count past that bound (less [`PRUNE_MARGIN`] of the
    /// costs' scale, for rounding). Each candidate's cost is the same expression as in
    /// [`Self::best_exhaustive`], and a tie goes to the lower pattern number, so the choice is
    /// the exhaustive search's, bit for bit; the exhaustive search runs when the bound does not
    /// hold (no gas weight, a demand not finite or too large).
    fn best_in(&self, demand: Wrench, base: u8, free: u8, gas_adjust: f64) -> Choice {
        let q = &self.weights;
        let gas = q.gas + gas_adjust;
        let demand_norm = q.norm2(demand);
        let Some(scale) = self.cost_scale else {
            return self.best_exhaustive(demand, base, free, gas_adjust);
        };
        // A bound is only as good as the costs are finite and well scaled.
        if !(gas > 0.0 && demand_norm < 1e100 && libm::fabs(gas_adjust) < 1e100) {
            return self.best_exhaustive(demand, base, free, gas_adjust);
        }
        let margin = PRUNE_MARGIN
            * (1.0
                + scale
                + demand_norm
                + OPEN_VALVES[PATTERN_COUNT - 1] * (libm::fabs(gas_adjust) + gas));
        let (dx, dy, dt) = (
            2.0 * (q.force * demand.fx),
            2.0 * (q.force * demand.fy),
            2.0 * (q.torque * demand.tz),
        );
        let base = usize::from(base);
        let free = usize::from(free) & !base;
        let base_valves = OPEN_VALVES[base & (PATTERN_COUNT - 1)];
        let (mut best_p, mut best_c) = (base, f64::INFINITY);
        for (n, range) in VALVES_START.windows(2).enumerate() {
            // Every pattern from here on opens `base_valves + n` valves or more.
            if gas * (base_valves + n as f64) - demand_norm - margin > best_c {
                break;
            }
            let (Some(&from), Some(&to)) = (range.first(), range.last()) else {
                break;
            };
            for &sub in BY_VALVES.get(from..to).unwrap_or(&[]) {
                let sub = usize::from(sub);
                if sub & !free != 0 {
                    continue;
                }
                let p = base | sub;
                let e = &self.entries[p & (PATTERN_COUNT - 1)];
                let w = &e.wrench;
                let c = e.base_cost - (w.fx * dx + w.fy * dy + w.tz * dt)
                    + gas_adjust * OPEN_VALVES[p & (PATTERN_COUNT - 1)];
                if c < best_c || (c == best_c && p < best_p) {
                    best_p = p;
                    best_c = c;
                }
            }
        }
        Choice {
            pattern: best_p as u8,
            cost: best_c + demand_norm,
        }
    }

    /// [`Self::best_in`] by enumerating every subset of `free`, in ascending order: the
    /// reference the pruned search is proven equal to, and its fallback.
    fn best_exhaustive(&self, demand: Wrench, base: u8, free: u8, gas_adjust: f64) -> Choice {
        let q = &self.weights;
        // Twice the weighted demand: `2 (a b) = (2 a) b` exactly in binary floating point, so
        // the cost is bit for bit `c(p) − 2 W(p)ᵀ Q D` with one multiplication less.
        let (dx, dy, dt) = (
            2.0 * (q.force * demand.fx),
            2.0 * (q.force * demand.fy),
            2.0 * (q.torque * demand.tz),
        );
        // Word-sized pattern arithmetic: no narrowing after every step.
        let base = usize::from(base);
        let free = usize::from(free) & !base;
        let (mut best_p, mut best_c) = (base, f64::INFINITY);
        // Subsets of `free` in ascending order: 0, then (s − free) & free until it wraps to 0.
        let mut sub = 0usize;
        loop {
            let p = base | sub;
            let e = &self.entries[p & (PATTERN_COUNT - 1)];
            let w = &e.wrench;
            let c = e.base_cost - (w.fx * dx + w.fy * dy + w.tz * dt)
                + gas_adjust * OPEN_VALVES[p & (PATTERN_COUNT - 1)];
            if c < best_c {
                best_p = p;
                best_c = c;
            }
            sub = sub.wrapping_sub(free) & free;
            if sub == 0 {
                break;
            }
        }
        Choice {
            pattern: best_p as u8,
            cost: best_c + q.norm2(demand),
        }
    }
}

impl PatternTable {
    /// The slot pattern for a modulator whose valves, once opened, stay commanded `h` slots and
    /// then flow `h' = h + δ` slots (δ = close delay − open delay, in slots; 0 for ideal valves):
    /// among the patterns with every `forced` valve open, the one whose commitment best makes
    /// `T = h·D + e` over the next `h` slots. A candidate `p` splits into the valves kept open,
    /// `s = p ∩ open` (which must include `forced`), giving `W(s)` for this slot, and those newly
    /// opened, `m = p ∖ open`, giving `h'·W(m)` over their minimum pulse:
    ///
    /// ```text
    /// J_h(p) = ‖T − W(s) − h'·W(m)‖²_Q / h² + w_gas (n(s) + h'·n(m)) / h
    ///        = (h'/h)² (‖(T − W(s))/h' − W(m)‖²_Q + w_gas (h/h') n(m)) + w_gas n(s)/h
    /// ```
    ///
    /// so for each `s` the best `m` is a precomputed-form search over the shut valves: at most 256
    /// candidates in all. With `h = 1, δ = 0` this is [`PatternTable::best`] against `D + e`.
    /// Returns the pattern and `J_h`.
    pub fn best_committed(
        &self,
        demand: Wrench,
        err: Wrench,
        forced: u8,
        open: u8,
        h: u8,
        delta: i8,
    ) -> Choice {
        let hf = f64::from(h.max(1));
        let h2 = (hf + f64::from(delta)).max(1.0);
        let open = open | forced;
        let target = demand * hf + err;
        let kept_free = open & !forced;
        let g = self.weights.gas;
        let scale = (h2 / hf) * (h2 / hf);
        let mut best = Choice {
            pattern: forced,
            cost: f64::INFINITY,
        };
        let mut sub = 0u8;
        loop {
            let s = forced | sub;
            let d = (target - self.wrench(s)) * (1.0 / h2);
            let m = self.best_in(d, 0, !open, g * (hf / h2 - 1.0));
            let c = scale * m.cost + g * OPEN_VALVES[usize::from(s)] / hf;
            if c < best.cost {
                best = Choice {
                    pattern: s | m.pattern,
                    cost: c,
                };
            }
            sub = sub.wrapping_sub(kept_free) & kept_free;
            if sub == 0 {
                break;
            }
        }
        best
    }
}

mod baseline;
mod modulator;
mod valves;

pub use baseline::*;
pub use modulator::*;
pub use valves::*;

#[cfg(test)]
mod tests;
