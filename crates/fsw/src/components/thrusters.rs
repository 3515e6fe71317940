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
}

impl PatternTable {
    /// Precomputes every pattern's wrench and demand-free cost.
    pub fn new(g: &ThrusterGeometry, weights: AllocWeights) -> Self {
        let mut entries = [PatternEntry {
            wrench: Wrench::ZERO,
            base_cost: 0.0,
        }; PATTERN_COUNT];
        let mut reach = Wrench::ZERO;
        for p in 0..PATTERN_COUNT {
            let w = g.pattern_wrench(p as u8);
            entries[p] = PatternEntry {
                wrench: w,
                base_cost: weights.norm2(w) + weights.gas * OPEN_VALVES[p],
            };
            reach.fx = reach.fx.max(libm::fabs(w.fx));
            reach.fy = reach.fy.max(libm::fabs(w.fy));
            reach.tz = reach.tz.max(libm::fabs(w.tz));
        }
        Self {
            entries,
            weights,
            reach,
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
    fn best_in(&self, demand: Wrench, base: u8, free: u8, gas_adjust: f64) -> Choice {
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

/// Most valve slots one control cycle may hold.
pub const MAX_SLOTS: usize = 16;

/// Why a modulator configuration was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ModulatorError {
    /// Slot count zero or above [`MAX_SLOTS`].
    BadSlotCount,
    /// Minimum on-time of zero slots.
    ZeroMinOn,
}

impl core::fmt::Display for ModulatorError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ModulatorError::BadSlotCount => {
                write!(f, "the slot count is zero or above {MAX_SLOTS}")
            }
            ModulatorError::ZeroMinOn => write!(f, "the minimum on-time is zero slots"),
        }
    }
}

impl core::error::Error for ModulatorError {}

/// The valve patterns of one control cycle, one per slot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ValveSchedule<const S: usize> {
    /// Pattern for each slot, in time order.
    pub slots: [u8; S],
}

impl<const S: usize> ValveSchedule<S> {
    /// All valves shut for the cycle.
    pub const SHUT: Self = Self { slots: [0; S] };

    /// The pattern of slot `s` (shut outside the cycle).
    pub fn slot(&self, s: usize) -> u8 {
        self.slots.get(s).copied().unwrap_or(0)
    }

    /// Valve-slots open over the cycle (gas use in units of one jet for one slot).
    pub fn valve_slots(&self) -> u32 {
        self.slots.iter().map(|p| p.count_ones()).sum()
    }

    /// The mean wrench over the cycle: what the controller should take as the thrusters'
    /// contribution this cycle (momentum targets, expected acceleration).
    pub fn mean_wrench(&self, table: &PatternTable) -> Wrench {
        let mut w = Wrench::ZERO;
        for p in self.slots {
            w += table.wrench(p);
        }
        w * (1.0 / S as f64)
    }
}

/// Sigma-delta modulator over `S` slots per cycle, with minimum on-time.
#[derive(Clone, Copy, Debug)]
pub struct Modulator<const S: usize> {
    min_on: u8,
    /// Flow time minus command time of a pulse (slots): close delay − open delay.
    delta: i8,
    /// Consecutive slots each valve has been open (0 = shut).
    on_run: [u8; THRUSTER_COUNT],
    /// Accumulated shortfall (wrench × slots).
    err: Wrench,
    /// Carry the shortfall across cycles (true), or restart each cycle from zero.
    carry: bool,
}

impl<const S: usize> Modulator<S> {
    /// A modulator whose valves stay open at least `min_on_slots` slots once opened.
    pub fn new(min_on_slots: u8, carry: bool) -> Result<Self, ModulatorError> {
        if S == 0 || S > MAX_SLOTS {
            return Err(ModulatorError::BadSlotCount);
        }
        if min_on_slots == 0 {
            return Err(ModulatorError::ZeroMinOn);
        }
        Ok(Self {
            min_on: min_on_slots,
            delta: 0,
            on_run: [0; THRUSTER_COUNT],
            err: Wrench::ZERO,
            carry,
        })
    }

    /// A modulator for real valves with timing `t` (slots): pulses are commanded at least
    /// [`ValveTiming::command_min_on`] slots so that the flow time is linear in the command time,
    /// `flow = command + δ`, and every rising edge books the pulse's offset δ.
    pub fn for_valves(t: &ValveTiming, carry: bool) -> Result<Self, ModulatorError> {
        let mut m = Self::new(t.command_min_on(), carry)?;
        m.delta = t.pulse_offset();
        Ok(m)
    }

    /// Commanded minimum pulse (slots).
    pub fn min_on(&self) -> u8 {
        self.min_on
    }

    /// The accumulated shortfall (wrench × slots).
    pub fn shortfall(&self) -> Wrench {
        self.err
    }

    /// Records that the valves were shut regardless (Safe, valves disabled): forgets the
    /// shortfall and the valves' on-times.
    pub fn force_shut(&mut self) {
        self.on_run = [0; THRUSTER_COUNT];
        self.err = Wrench::ZERO;
    }

    /// Valves that must stay open in the next slot (opened less than `min_on` slots ago).
    pub fn must_stay_on(&self) -> u8 {
        let mut m = 0u8;
        for (i, r) in self.on_run.iter().enumerate() {
            if *r > 0 && *r < self.min_on {
                m |= 1 << i;
            }
        }
        m
    }

    /// Valves open in the last slot planned.
    pub fn open(&self) -> u8 {
        let mut m = 0u8;
        for (i, r) in self.on_run.iter().enumerate() {
            if *r > 0 {
                m |= 1 << i;
            }
        }
        m
    }

    /// Plans one cycle's slots for `demand` (N, N, N·m, base frame). A non-finite demand is
    /// treated as zero.
    pub fn plan(&mut self, table: &PatternTable, demand: Wrench) -> ValveSchedule<S> {
        let demand = if demand.is_finite() {
            demand
        } else {
            Wrench::ZERO
        };
        if !self.carry {
            self.err = Wrench::ZERO;
        }
        let h = self.min_on;
        let reach = table.reach() * f64::from(h);
        let mut out = ValveSchedule::SHUT;
        for slot in out.slots.iter_mut() {
            let open = self.open();
            let p = table
                .best_committed(demand, self.err, self.must_stay_on(), open, h, self.delta)
                .pattern;
            *slot = p;
            // A pulse flows δ slots longer (or shorter) than commanded: book it at its rising edge.
            let rising = p & !open;
            let e =
                self.err + demand - table.wrench(p) - table.wrench(rising) * f64::from(self.delta);
            self.err = Wrench::new(
                e.fx.clamp(-reach.fx, reach.fx),
                e.fy.clamp(-reach.fy, reach.fy),
                e.tz.clamp(-reach.tz, reach.tz),
            );
            for (i, r) in self.on_run.iter_mut().enumerate() {
                *r = if p & (1 << i) != 0 {
                    r.saturating_add(1)
                } else {
                    0
                };
            }
        }
        out
    }
}

/// Solenoid valve timing, in slots (base ticks), as the valve behaves: it opens `open_delay`
/// after its drive bit is set, stays open at least `min_on` once open, starts closing when the bit
/// is clear and the minimum is served, and shuts `close_delay` later (gas flows while closing).
///
/// A commanded pulse of `L` slots therefore flows `max(L − open_delay, min_on) + close_delay`
/// slots: linear, `L + δ` with `δ = close_delay − open_delay`, once `L ≥ min_on + open_delay`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ValveTiming {
    /// Drive bit set to gas flowing (slots).
    pub open_delay: u8,
    /// Drive bit cleared (after the minimum on-time) to gas stopped (slots).
    pub close_delay: u8,
    /// Least time open once open (slots).
    pub min_on: u8,
}

impl ValveTiming {
    /// Ideal valves: no delays, minimum on-time `min_on` slots.
    pub const fn ideal(min_on: u8) -> Self {
        Self {
            open_delay: 0,
            close_delay: 0,
            min_on,
        }
    }

    /// From times in seconds and the slot length `slot` (s), each rounded to the nearest slot
    /// (minimum on-time at least 1, all at most 100).
    pub fn from_secs(open_delay: f64, close_delay: f64, min_on: f64, slot: f64) -> Self {
        let q = |t: f64, lo: f64| {
            let n = libm::round(t / slot);
            if n.is_nan() || n < lo {
                lo as u8
            } else if n > 100.0 {
                100
            } else {
                n as u8
            }
        };
        Self {
            open_delay: q(open_delay, 0.0),
            close_delay: q(close_delay, 0.0),
            min_on: q(min_on, 1.0),
        }
    }

    /// Shortest commanded pulse whose flow time is linear in its length: `min_on + open_delay`.
    pub fn command_min_on(&self) -> u8 {
        self.min_on.saturating_add(self.open_delay).max(1)
    }

    /// Flow time minus command time for such pulses: `close_delay − open_delay` (slots).
    pub fn pulse_offset(&self) -> i8 {
        (i16::from(self.close_delay) - i16::from(self.open_delay)).clamp(-127, 127) as i8
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    Shut,
    Opening(u8),
    Open(u8),
    Closing(u8),
}

/// A model of the eight valves at slot resolution, stepped with the drive bits of each slot:
/// predicts which jets are flowing, for the thrust the controller and FDIR should expect.
#[derive(Clone, Copy, Debug)]
pub struct ValveModel {
    timing: ValveTiming,
    phase: [Phase; THRUSTER_COUNT],
}

impl ValveModel {
    /// All valves shut.
    pub const fn new(timing: ValveTiming) -> Self {
        Self {
            timing,
            phase: [Phase::Shut; THRUSTER_COUNT],
        }
    }

    /// The timing modelled.
    pub fn timing(&self) -> &ValveTiming {
        &self.timing
    }

    /// Changes the timing, keeping each valve's phase.
    pub fn set_timing(&mut self, timing: ValveTiming) {
        self.timing = timing;
    }

    /// Applies one slot's drive bits; returns the jets flowing during that slot.
    pub fn step(&mut self, drive: u8) -> u8 {
        let t = self.timing;
        let mut flowing = 0u8;
        for (i, ph) in self.phase.iter_mut().enumerate() {
            let cmd = drive & (1 << i) != 0;
            *ph = match *ph {
                Phase::Shut if cmd && t.open_delay == 0 => Phase::Open(0),
                Phase::Shut if cmd => Phase::Opening(0),
                Phase::Shut => Phase::Shut,
                Phase::Opening(n) if n + 1 >= t.open_delay => Phase::Open(0),
                Phase::Opening(n) => Phase::Opening(n + 1),
                Phase::Open(n) if !cmd && n.saturating_add(1) >= t.min_on => {
                    if t.close_delay == 0 {
                        Phase::Shut
                    } else {
                        Phase::Closing(0)
                    }
                }
                Phase::Open(n) => Phase::Open(n.saturating_add(1)),
                Phase::Closing(n) if n + 1 >= t.close_delay => Phase::Shut,
                Phase::Closing(n) => Phase::Closing(n + 1),
            };
            if matches!(*ph, Phase::Open(_) | Phase::Closing(_)) {
                flowing |= 1 << i;
            }
        }
        flowing
    }

    /// What [`ValveModel::step`] would return over `slots`, without changing the model.
    pub fn predict<const S: usize>(&self, slots: &ValveSchedule<S>) -> ValveSchedule<S> {
        let mut m = *self;
        let mut out = ValveSchedule::SHUT;
        for (o, d) in out.slots.iter_mut().zip(slots.slots) {
            *o = m.step(d);
        }
        out
    }

    /// Forgets everything: all shut (after power to the valves was cut).
    pub fn reset(&mut self) {
        self.phase = [Phase::Shut; THRUSTER_COUNT];
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_open_valve_table_counts_each_patterns_bits() {
        for p in 0..=255u8 {
            let bits = (0..8).filter(|i| p & (1 << i) != 0).count();
            assert_eq!(
                OPEN_VALVES[usize::from(p)],
                bits as f64,
                "pattern {p:#010b}"
            );
        }
    }

    /// The testbed: Ø 0.5 m base, 1 N jets.
    fn geom() -> ThrusterGeometry {
        ThrusterGeometry::square_pairs(0.25, 1.0).unwrap()
    }

    /// SplitMix64, for reproducible random demands.
    struct Rng(u64);
    impl Rng {
        fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        /// Uniform in [-a, a].
        fn sym(&mut self, a: f64) -> f64 {
            ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * a
        }
    }

    /// Brute force: every pattern's wrench summed from the jets and its cost written out directly.
    fn brute_force(g: &ThrusterGeometry, q: &AllocWeights, d: Wrench) -> Choice {
        let mut best = Choice {
            pattern: 0,
            cost: f64::INFINITY,
        };
        for p in 0..=255u8 {
            let mut w = Wrench::ZERO;
            for i in 0..8 {
                if p & (1 << i) != 0 {
                    w += g.thrusters()[i].wrench();
                }
            }
            let e = w - d;
            let j = q.force * (e.fx * e.fx + e.fy * e.fy)
                + q.torque * e.tz * e.tz
                + q.gas * f64::from(p.count_ones());
            if j < best.cost {
                best = Choice {
                    pattern: p,
                    cost: j,
                };
            }
        }
        best
    }

    #[test]
    fn square_layout_is_paired_and_balanced() {
        let g = geom();
        let a = 0.25 * core::f64::consts::FRAC_1_SQRT_2;
        // Every jet has a twin with the opposite wrench, and all eight sum to zero.
        let total = g.pattern_wrench(0xFF);
        assert!(total.fx.abs() + total.fy.abs() + total.tz.abs() < 1e-12);
        for i in 0..8 {
            let w = g.column(i);
            assert!((w.fx * w.fx + w.fy * w.fy - 1.0).abs() < 1e-12);
            // Even jets turn the base counter-clockwise, odd jets clockwise, arm r/√2.
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            assert!((w.tz - sign * a).abs() < 1e-12, "{i}");
        }
        // The robot description's jets 0, 1 and 7, in valve-bit order.
        let h = core::f64::consts::FRAC_1_SQRT_2;
        let t = g.thrusters();
        assert_eq!(t[0].position, [0.25, 0.0]);
        assert!((t[0].direction[0] + h).abs() < 1e-12 && (t[0].direction[1] - h).abs() < 1e-12);
        assert!((t[1].direction[0] + h).abs() < 1e-12 && (t[1].direction[1] + h).abs() < 1e-12);
        assert!(t[7].position[0].abs() < 1e-12 && t[7].position[1] == -0.25);
        assert!((t[7].direction[0] + h).abs() < 1e-12 && (t[7].direction[1] - h).abs() < 1e-12);
        assert_eq!(PinvPwm::<4>::new(&g, 2).unwrap().frame_slots(), 4);
        assert_eq!(PinvPwm::<4>::new(&g, 12).unwrap().frame_slots(), 24);
    }

    #[test]
    fn geometry_validation() {
        let mut t = *geom().thrusters();
        t[3].direction = [1.0, 1.0];
        assert_eq!(ThrusterGeometry::new(t), Err(GeometryError::NotUnit(3)));
        let mut t = *geom().thrusters();
        t[5].thrust = 0.0;
        assert_eq!(
            ThrusterGeometry::new(t),
            Err(GeometryError::NonPositiveThrust(5))
        );
        let mut t = *geom().thrusters();
        t[0].position[1] = f64::NAN;
        assert_eq!(ThrusterGeometry::new(t), Err(GeometryError::NotFinite(0)));
        // All jets along x through the origin: no y force, no torque.
        let t = [Thruster {
            position: [0.0, 0.0],
            direction: [1.0, 0.0],
            thrust: 1.0,
        }; 8];
        assert_eq!(ThrusterGeometry::new(t), Err(GeometryError::Uncontrollable));
    }

    #[test]
    fn search_equals_brute_force() {
        let g = geom();
        let mut rng = Rng(0x5EED);
        for q in [
            AllocWeights::DEFAULT,
            AllocWeights {
                force: 1.0,
                torque: 1.0,
                gas: 0.0,
            },
            AllocWeights {
                force: 3.0,
                torque: 100.0,
                gas: 0.5,
            },
        ] {
            let table = PatternTable::new(&g, q);
            let mut same = 0;
            let mut ties = 0;
            for _ in 0..20_000 {
                let d = Wrench::new(rng.sym(2.5), rng.sym(2.5), rng.sym(0.8));
                let fast = table.best(d);
                let slow = brute_force(&g, &q, d);
                let tol = 1e-9 * (1.0 + slow.cost.abs());
                assert!(
                    (fast.cost - slow.cost).abs() <= tol,
                    "{d:?}: {fast:?} vs {slow:?}"
                );
                if fast.pattern == slow.pattern {
                    same += 1;
                } else {
                    // Only an exact tie may pick a different pattern.
                    assert!((table.cost(slow.pattern, d) - fast.cost).abs() <= tol);
                    ties += 1;
                }
            }
            assert_eq!(same + ties, 20_000);
            // With a gas cost, patterns that fire both jets of a pair never win, so ties vanish.
            if q.gas > 0.0 {
                assert_eq!(ties, 0, "{q:?}");
            }
        }
    }

    #[test]
    fn constrained_search_honours_masks() {
        let table = PatternTable::new(&geom(), AllocWeights::DEFAULT);
        let d = Wrench::new(0.8, -0.3, 0.05);
        for must_on in [0u8, 0x01, 0x81, 0xF0] {
            for must_off in [0u8, 0x02, 0x0C] {
                let c = table.best_with(d, must_on, must_off);
                let must_off = must_off & !must_on;
                assert_eq!(c.pattern & must_on, must_on);
                assert_eq!(c.pattern & must_off, 0);
                for p in 0..=255u8 {
                    if p & must_on == must_on && p & must_off == 0 {
                        assert!(table.cost(p, d) >= c.cost - 1e-12);
                    }
                }
            }
        }
    }

    /// The split search of `best_committed` equals the direct formula evaluated over all 256.
    #[test]
    fn committed_search_equals_direct() {
        let q = AllocWeights::DEFAULT;
        let table = PatternTable::new(&geom(), q);
        let mut rng = Rng(0xC0FFEE);
        for _ in 0..5_000 {
            let d = Wrench::new(rng.sym(1.5), rng.sym(1.5), rng.sym(0.3));
            let e = Wrench::new(rng.sym(2.0), rng.sym(2.0), rng.sym(0.4));
            let open = (rng.next_u64() & 0xFF) as u8;
            let forced = open & (rng.next_u64() & 0xFF) as u8;
            let h = 1 + (rng.next_u64() % 20) as u8;
            let delta = -((rng.next_u64() % 3) as i8);
            let hf = f64::from(h);
            let h2 = (hf + f64::from(delta)).max(1.0);
            let direct = |p: u8| {
                let new = p & !open;
                let kept = p & open;
                let w = table.wrench(kept) + table.wrench(new) * h2;
                let gas = f64::from(kept.count_ones()) + h2 * f64::from(new.count_ones());
                q.norm2(d * hf + e - w) / (hf * hf) + q.gas * gas / hf
            };
            let mut best = (0u8, f64::INFINITY);
            for p in 0..=255u8 {
                if p & forced == forced && direct(p) < best.1 {
                    best = (p, direct(p));
                }
            }
            let c = table.best_committed(d, e, forced, open, h, delta);
            assert_eq!(c.pattern & forced, forced);
            let tol = 1e-9 * (1.0 + best.1.abs());
            assert!((c.cost - best.1).abs() <= tol, "{c:?} vs {best:?}");
            assert!((direct(c.pattern) - best.1).abs() <= tol);
        }
    }

    /// The robot description's valves: open 8 ms, close 6 ms, minimum open 12 ms, 1 ms slots.
    /// Every component counts: a NaN or infinity in any one is not finite.
    #[test]
    fn wrench_is_finite_in_every_component() {
        assert!(Wrench::new(0.1, -0.2, 0.3).is_finite());
        for w in [
            Wrench::new(f64::NAN, 0.0, 0.0),
            Wrench::new(0.0, f64::NAN, 0.0),
            Wrench::new(0.0, 0.0, f64::NAN),
            Wrench::new(0.0, f64::INFINITY, 0.0),
            Wrench::new(0.0, 0.0, f64::NEG_INFINITY),
        ] {
            assert!(!w.is_finite(), "{w:?}");
        }
    }

    /// A demand with a NaN in fy or tz shuts every valve for that cycle (as a NaN in fx does),
    /// and leaves nothing behind: the cycles after follow the demand as if it never came.
    #[test]
    fn a_non_finite_demand_is_zero_and_forgotten() {
        let table = PatternTable::new(&geom(), AllocWeights::DEFAULT);
        let d = Wrench::new(0.3, -0.2, 0.05);
        let fly = |bad: Option<Wrench>| {
            let mut m = Modulator::<4>::new(2, true).unwrap();
            let mut p = PinvPwm::<4>::new(&geom(), 2).unwrap();
            let mut sum = Wrench::ZERO;
            let mut pwm = Wrench::ZERO;
            for k in 0..250 {
                let demand = match bad {
                    Some(b) if k == 10 => b,
                    _ if k == 10 => Wrench::ZERO,
                    _ => d,
                };
                let s = m.plan(&table, demand);
                let q = p.plan(demand);
                if k == 10 {
                    assert_eq!(s.valve_slots(), 0, "{demand:?}");
                }
                sum += s.mean_wrench(&table);
                pwm += q.mean_wrench(&table);
            }
            (sum, pwm)
        };
        let clean = fly(None);
        for bad in [
            Wrench::new(0.3, f64::NAN, 0.05),
            Wrench::new(0.3, -0.2, f64::NAN),
            Wrench::new(f64::INFINITY, -0.2, 0.05),
        ] {
            assert_eq!(fly(Some(bad)), clean, "{bad:?}");
        }
        // And the clean run follows the demand over the 249 cycles it was asked for.
        let mean = clean.0 * (1.0 / 250.0);
        let want = d * (249.0 / 250.0);
        assert!((mean - want).is_finite());
        assert!(libm::fabs(mean.fx - want.fx) < 0.02, "{mean:?}");
        assert!(libm::fabs(mean.fy - want.fy) < 0.02, "{mean:?}");
        assert!(libm::fabs(mean.tz - want.tz) < 0.005, "{mean:?}");
    }

    /// A matrix with every term non-zero: the determinant by hand, the inverse checked by its
    /// product, and singular or non-finite matrices refused.
    #[test]
    #[allow(clippy::needless_range_loop)] // matrix indices read as written
    fn det3_and_inv3_on_a_full_matrix() {
        let m = [[4.0, -1.0, 2.0], [3.0, 5.0, -2.0], [1.0, 0.5, 6.0]];
        // 4(30 + 1) + 1(18 + 2) + 2(1.5 − 5) = 124 + 20 − 7
        assert_eq!(det3(&m), 137.0);
        let inv = inv3(&m).expect("regular");
        for r in 0..3 {
            for c in 0..3 {
                let p: f64 = (0..3).map(|k| m[r][k] * inv[k][c]).sum();
                let i = if r == c { 1.0 } else { 0.0 };
                assert!(libm::fabs(p - i) < 1e-12, "({r}, {c}): {p}");
            }
        }
        // Cofactor (0, 1) of the inverse by hand: −(−1·6 − 2·0.5)/137 = 7/137.
        assert!(libm::fabs(inv[0][1] - 7.0 / 137.0) < 1e-15);
        let singular = [[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.5, -1.0, 2.0]];
        assert_eq!(det3(&singular), 0.0);
        assert!(inv3(&singular).is_none());
        assert!(inv3(&[[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).is_none());
    }

    /// Singular is judged against the matrix's own scale cubed: a determinant of 1e-4 is
    /// singular for terms of 1 000 (1e-12 of 1e9), and the same matrix scaled down is not.
    #[test]
    fn inv3_judges_singularity_against_the_scale_cubed() {
        let big = [[1000.0, 0.0, 0.0], [0.0, 1000.0, 0.0], [0.0, 0.0, 1e-10]];
        assert_eq!(det3(&big), 1e-4);
        assert!(inv3(&big).is_none(), "1e-4 against 1e-3");
        let small = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1e-10]];
        let inv = inv3(&small).expect("1e-10 against 1e-12");
        assert!(libm::fabs(inv[2][2] - 1e10) < 1.0, "{inv:?}");
    }

    /// A demand beyond the jets' reach: the duties are scaled together so the largest is
    /// exactly 1, keeping the direction of the within-reach solution.
    #[test]
    fn pinv_duties_beyond_reach_are_scaled_together_onto_one() {
        let p = PinvPwm::<4>::new(&geom(), 2).unwrap();
        let within = Wrench::new(0.3, -0.2, 0.04);
        let a = p.duties(within);
        let peak_a = a.iter().fold(0.0f64, |m, v| m.max(*v));
        assert!(peak_a > 0.0 && peak_a < 1.0, "{a:?}");
        let k = 3.0 / peak_a;
        let b = p.duties(within * k);
        let peak_b = b.iter().fold(0.0f64, |m, v| m.max(*v));
        assert!(libm::fabs(peak_b - 1.0) < 1e-12, "{b:?}");
        for i in 0..THRUSTER_COUNT {
            assert!(
                libm::fabs(b[i] - a[i] / peak_a) < 1e-12,
                "jet {i}: {a:?} → {b:?}"
            );
        }
    }

    /// The square layout moved off the base's centre (the arms' mass shifts the centre of the
    /// base frame): the Gram matrix gains off-diagonal terms. The pseudo-inverse baseline's
    /// duties still make the demand, checked against the jets' own wrenches, and its PWM frame
    /// delivers those duties to the slot.
    #[test]
    fn pinv_pwm_reproduces_the_demand_on_an_offset_layout() {
        let mut t = *geom().thrusters();
        for j in t.iter_mut() {
            j.position = [j.position[0] + 0.04, j.position[1] - 0.03];
        }
        let g = ThrusterGeometry::new(t).unwrap();
        let gram = g.gram();
        assert!(
            libm::fabs(gram[0][2]) > 1e-3 && libm::fabs(gram[1][2]) > 1e-3,
            "{gram:?}"
        );
        let mut p = PinvPwm::<4>::new(&g, 2).unwrap();
        let mut rng = Rng(7);
        for _ in 0..200 {
            let d = Wrench::new(rng.sym(0.3), rng.sym(0.3), rng.sym(0.05));
            let duty = p.duties(d);
            assert!(duty.iter().all(|u| (0.0..=1.0).contains(u)), "{duty:?}");
            let mut made = Wrench::ZERO;
            for (i, u) in duty.iter().enumerate() {
                let j = t[i];
                let [dx, dy] = j.direction;
                made +=
                    Wrench::new(dx, dy, j.position[0] * dy - j.position[1] * dx) * (j.thrust * u);
            }
            let e = made - d;
            assert!(
                libm::fabs(e.fx) < 1e-9 && libm::fabs(e.fy) < 1e-9 && libm::fabs(e.tz) < 1e-9,
                "{d:?} made {made:?}"
            );
        }
        // One PWM frame of a demand: each jet open for its duty's share of the frame.
        let d = Wrench::new(0.4, -0.3, 0.02);
        let duty = p.duties(d);
        let frame = usize::from(p.frame_slots());
        let mut open = [0usize; THRUSTER_COUNT];
        for _ in 0..frame / 4 {
            let s = p.plan(d);
            for k in 0..4 {
                for (i, n) in open.iter_mut().enumerate() {
                    *n += usize::from(s.slot(k) & (1 << i) != 0);
                }
            }
        }
        // Whole slots, nearest; a pulse shorter than the minimum on-time (2) goes to 0 or 2,
        // whichever is nearer.
        for i in 0..THRUSTER_COUNT {
            let want = duty[i] * frame as f64;
            let slots = match libm::round(want) {
                r if r > 0.0 && r < 2.0 => {
                    if want >= 1.0 {
                        2.0
                    } else {
                        0.0
                    }
                }
                r => r,
            };
            assert_eq!(open[i] as f64, slots, "jet {i}: for duty {}", duty[i]);
            assert!(libm::fabs(open[i] as f64 - want) <= 1.0, "jet {i}");
        }
        assert!(open.iter().sum::<usize>() > 0);
    }

    fn robot_valves() -> ValveTiming {
        ValveTiming::from_secs(0.008, 0.006, 0.012, 1e-3)
    }

    #[test]
    fn valve_model_pulse_shapes() {
        let t = robot_valves();
        assert_eq!((t.open_delay, t.close_delay, t.min_on), (8, 6, 12));
        assert_eq!((t.command_min_on(), t.pulse_offset()), (20, -2));
        for len in [1usize, 5, 12, 20, 21, 30] {
            let mut m = ValveModel::new(t);
            let mut first = None;
            let mut flow = 0;
            for k in 0..100 {
                let f = m.step(if k < len { 0x01 } else { 0 });
                if f != 0 {
                    first.get_or_insert(k);
                    flow += 1;
                }
            }
            // Flow starts 8 slots after the command and lasts max(L − 8, 12) + 6 slots.
            assert_eq!(first, Some(8), "{len}");
            assert_eq!(flow, len.saturating_sub(8).max(12) + 6, "{len}");
        }
        let mut ideal = ValveModel::new(ValveTiming::ideal(1));
        assert_eq!([ideal.step(3), ideal.step(1), ideal.step(0)], [3, 1, 0]);
    }

    /// With the robot's valves as the truth, the modulator that knows their timing delivers the
    /// demanded mean wrench; one that takes them for ideal (same 12 ms minimum) over-delivers.
    #[test]
    fn modulator_with_valve_timing_delivers_mean_demand() {
        let table = PatternTable::new(&geom(), AllocWeights::DEFAULT);
        let t = robot_valves();
        let demands = [
            Wrench::new(0.1, 0.0, 0.0),
            Wrench::new(-0.05, 0.2, 0.01),
            Wrench::new(0.3, -0.3, -0.03),
        ];
        for d in demands {
            let mean_of = |mut m: Modulator<4>| {
                let mut valves = ValveModel::new(t);
                let mut sum = Wrench::ZERO;
                let cycles = 2500; // 10 s
                for _ in 0..cycles {
                    for p in m.plan(&table, d).slots {
                        sum += table.wrench(valves.step(p));
                    }
                }
                sum * (1.0 / (4 * cycles) as f64)
            };
            let aware = mean_of(Modulator::for_valves(&t, true).unwrap());
            let naive = mean_of(Modulator::new(t.min_on, true).unwrap());
            let q = AllocWeights::DEFAULT;
            let ea = libm::sqrt(q.norm2(aware - d));
            let en = libm::sqrt(q.norm2(naive - d));
            std::println!("demand {d:?}: timing-aware error {ea:.4}, naive error {en:.4}");
            assert!(ea < 0.01, "{aware:?}");
            assert!(ea < en);
        }
    }

    #[test]
    fn modulator_honours_min_on_time() {
        let table = PatternTable::new(&geom(), AllocWeights::DEFAULT);
        let mut m = Modulator::<4>::new(2, true).unwrap();
        let mut rng = Rng(99);
        // Valve timeline across cycles: every pulse lasts at least 2 slots.
        let mut run = [0u32; 8];
        let mut shortest = u32::MAX;
        for _ in 0..5_000 {
            let d = Wrench::new(rng.sym(1.0), rng.sym(1.0), rng.sym(0.2));
            for p in m.plan(&table, d).slots {
                for (i, r) in run.iter_mut().enumerate() {
                    if p & (1 << i) != 0 {
                        *r += 1;
                    } else if *r > 0 {
                        shortest = shortest.min(*r);
                        *r = 0;
                    }
                }
            }
        }
        assert!(shortest >= 2 && shortest != u32::MAX, "{shortest}");
        assert_eq!(
            Modulator::<0>::new(1, true).err(),
            Some(ModulatorError::BadSlotCount)
        );
        assert_eq!(
            Modulator::<4>::new(0, true).err(),
            Some(ModulatorError::ZeroMinOn)
        );
    }

    #[test]
    fn modulator_tracks_small_demand_on_average() {
        // 0.1 N along x is a tenth of one jet: the mean over 1 s matches it closely.
        let table = PatternTable::new(&geom(), AllocWeights::DEFAULT);
        let mut m = Modulator::<4>::new(2, true).unwrap();
        let d = Wrench::new(0.1, 0.0, 0.0);
        let mut sum = Wrench::ZERO;
        for _ in 0..250 {
            sum += m.plan(&table, d).mean_wrench(&table);
        }
        let mean = sum * (1.0 / 250.0);
        assert!(
            (mean - d).fx.abs() < 2e-3 && mean.fy.abs() < 2e-3 && mean.tz.abs() < 1e-3,
            "{mean:?}"
        );
        // A NaN demand shuts down rather than propagating.
        let mut m = Modulator::<4>::new(2, true).unwrap();
        let s = m.plan(&table, Wrench::new(f64::NAN, 0.0, 0.0));
        assert_eq!(s, ValveSchedule::SHUT);
    }

    /// Figures for one allocator over a demand sequence.
    #[derive(Debug, Default)]
    struct Figures {
        /// RMS over cycles of the weighted error ‖mean wrench of the cycle − demand‖_Q.
        rms_cycle_error: f64,
        /// RMS over holds of the weighted error of the mean wrench over a 0.1 s hold.
        rms_hold_error: f64,
        /// Valve-seconds open (gas: × thrust = impulse, N·s).
        valve_seconds: f64,
    }

    const SLOT_S: f64 = 1e-3;

    fn evaluate(mut plan: impl FnMut(Wrench) -> ValveSchedule<4>, table: &PatternTable) -> Figures {
        let q = AllocWeights::DEFAULT;
        let mut rng = Rng(0xA110C);
        let mut f = Figures::default();
        let holds = 400;
        let cycles_per_hold = 25; // 0.1 s at 250 Hz
        let mut n = 0.0;
        for _ in 0..holds {
            let d = Wrench::new(rng.sym(1.0), rng.sym(1.0), rng.sym(0.2));
            let mut sum = Wrench::ZERO;
            for _ in 0..cycles_per_hold {
                let s = plan(d);
                let w = s.mean_wrench(table);
                f.rms_cycle_error += q.norm2(w - d);
                f.valve_seconds += f64::from(s.valve_slots()) * SLOT_S;
                sum += w;
                n += 1.0;
            }
            f.rms_hold_error += q.norm2(sum * (1.0 / cycles_per_hold as f64) - d);
        }
        f.rms_cycle_error = libm::sqrt(f.rms_cycle_error / n);
        f.rms_hold_error = libm::sqrt(f.rms_hold_error / holds as f64);
        f
    }

    /// The comparison the allocation is judged by: 400 random demands (fixed seed), each held for
    /// 25 cycles (0.1 s), |F_x|, |F_y| ≤ 1 N, |τ| ≤ 0.2 N·m, 4 slots of 1 ms per cycle, both
    /// allocators under the same minimum on-time (1, 2 and 12 slots; 12 ms is the robot
    /// description's valve). The gas weight trades gas for accuracy, so the modulator is run over
    /// a sweep of it and judged at the first weight that spends no more gas than the baseline:
    /// there its error must be lower. Figures are printed
    /// (`cargo test -p fsw pattern_search_beats -- --nocapture`).
    #[test]
    fn pattern_search_beats_pinv_pwm_baseline() {
        let g = geom();
        let scoring = PatternTable::new(&g, AllocWeights::DEFAULT);
        for min_on in [1u8, 2, 12] {
            let mut base = PinvPwm::<4>::new(&g, min_on).unwrap();
            let theirs = evaluate(|d| base.plan(d), &scoring);
            std::println!("min on-time {min_on} ms:");
            std::println!("  pseudo-inverse + PWM:              {theirs:?}");
            let mut judged = None;
            for gas in [1.0, 1.5, 2.0, 3.0] {
                let table = PatternTable::new(
                    &g,
                    AllocWeights {
                        gas,
                        ..AllocWeights::DEFAULT
                    },
                );
                let mut sd = Modulator::<4>::new(min_on, true).unwrap();
                let ours = evaluate(|d| sd.plan(&table, d), &scoring);
                std::println!("  sigma-delta search, gas weight {gas:3}: {ours:?}");
                if judged.is_none() && ours.valve_seconds <= theirs.valve_seconds {
                    judged = Some((gas, ours));
                }
            }
            // The judged figures: error of the wrench delivered over each hold (what integrates
            // into the base's velocity and position) at no more gas. The single-cycle error is
            // reported but not judged: the sigma-delta deliberately moves a cycle's shortfall
            // into the next.
            let (gas, ours) = judged.expect("some gas weight spends no more gas than the baseline");
            std::println!(
                "  judged at gas weight {gas}: hold error {:.4} vs {:.4} ({:.1}x lower), gas {:.2} vs {:.2} valve-s",
                ours.rms_hold_error,
                theirs.rms_hold_error,
                theirs.rms_hold_error / ours.rms_hold_error,
                ours.valve_seconds,
                theirs.valve_seconds
            );
            assert!(ours.rms_hold_error < 0.5 * theirs.rms_hold_error);
        }
    }
}
