//! Shared builders for the physics tests: random chains, ARL states, and a seeded runner.
#![allow(dead_code)]

use dynamics::arl::{ARL_CAPACITY, ArlParams, ArlRobot, ObjectParams};
use dynamics::model::{BaseJoint, Body, Inertial, Model};
use dynamics::{SVector, Vector2};
use proptest::test_runner::{Config, RngSeed, TestRunner};

/// A runner with a fixed seed and no regression files, so every run draws the same cases.
pub fn runner(cases: u32, seed: u64) -> TestRunner {
    TestRunner::new(Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    })
}

/// Uniform draws in [lo, hi) from a slice of unit draws, consumed in order.
pub struct Draws<'a> {
    unit: &'a [f64],
    at: usize,
}

impl<'a> Draws<'a> {
    pub fn new(unit: &'a [f64]) -> Self {
        Self { unit, at: 0 }
    }

    pub fn next(&mut self, lo: f64, hi: f64) -> f64 {
        let u = self.unit[self.at % self.unit.len()];
        self.at += 1;
        lo + (hi - lo) * u
    }
}

/// A serial chain of `links` bodies on a free base, with random lengths, masses, off-axis
/// centres of mass and joint offsets.
pub fn random_chain<const N: usize>(links: usize, d: &mut Draws) -> Model<N> {
    let base = Inertial {
        mass: d.next(5.0, 50.0),
        com: Vector2::new(d.next(-0.05, 0.05), d.next(-0.05, 0.05)),
        inertia: d.next(0.5, 2.0),
    };
    let mut m = Model::<N>::new(BaseJoint::Free, base).unwrap();
    let mut parent = 0;
    for _ in 0..links {
        let len = d.next(0.1, 0.5);
        let mass = d.next(0.2, 3.0);
        let joint = if parent == 0 {
            Vector2::new(d.next(0.1, 0.3), d.next(-0.1, 0.1))
        } else {
            Vector2::new(d.next(0.1, 0.5), d.next(-0.05, 0.05))
        };
        parent = m
            .add_body(Body {
                parent,
                joint,
                joint_offset: d.next(-0.5, 0.5),
                inertial: Inertial {
                    mass,
                    com: Vector2::new(d.next(0.0, len), d.next(-0.03, 0.03)),
                    inertia: mass * len * len / 12.0 * d.next(0.5, 1.5),
                },
            })
            .unwrap();
    }
    m.add_point("tip", parent, Vector2::new(d.next(0.1, 0.4), 0.0))
        .unwrap();
    m
}

/// A random state vector for `n` speeds with entries in [-scale, scale).
pub fn random_vec<const N: usize>(n: usize, scale: f64, d: &mut Draws) -> SVector<f64, N> {
    let mut v = SVector::<f64, N>::zeros();
    for i in 0..n {
        v[i] = d.next(-scale, scale);
    }
    v
}

/// The representative ARL robot, free-flying.
pub fn arl() -> ArlRobot {
    ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap()
}

/// A box-like object 0.3 m long with cups at its ends.
pub fn object() -> ObjectParams {
    ObjectParams {
        inertial: Inertial {
            mass: 3.0,
            com: Vector2::new(0.01, -0.005),
            inertia: 3.0 * (0.3f64 * 0.3 + 0.1 * 0.1) / 12.0,
        },
        cups: [Vector2::new(-0.15, 0.0), Vector2::new(0.15, 0.0)],
    }
}

/// The representative ARL robot free-flying, and again holding a 3 kg object (its centre of
/// mass between the cups) with arm 1's tip on cup 0.
pub fn free_and_holding() -> [ArlRobot; 2] {
    let mut holding = arl();
    let object = ObjectParams {
        inertial: Inertial {
            mass: 3.0,
            com: Vector2::zeros(),
            inertia: 0.03,
        },
        cups: [Vector2::new(-0.15, 0.0), Vector2::new(0.15, 0.0)],
    };
    holding.grasp(1, 0, &object).unwrap();
    [arl(), holding]
}

/// SplitMix64 from `seed`: uniform draws in [0, 1).
pub fn splitmix(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Relative infinity-norm difference ‖a − b‖∞ / max(‖b‖∞, floor) over the first `n` entries.
pub fn rel_diff<const N: usize>(
    a: &SVector<f64, N>,
    b: &SVector<f64, N>,
    n: usize,
    floor: f64,
) -> f64 {
    let mut num = 0.0f64;
    let mut den = floor;
    for i in 0..n {
        num = num.max((a[i] - b[i]).abs());
        den = den.max(b[i].abs());
    }
    num / den
}

pub type Arl = SVector<f64, ARL_CAPACITY>;
