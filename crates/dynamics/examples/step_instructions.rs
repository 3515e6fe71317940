//! The planar computed-torque step of `benches/computed_torque.rs` (`arl7/computed_torque_step`,
//! the same seeded inputs), its parts in functions of their own, for counting instructions with
//! valgrind's callgrind, which the machine's load does not change:
//!
//! ```sh
//! cargo build --profile bench -p dynamics --example step_instructions
//! valgrind --tool=callgrind --callgrind-out-file=step.out \
//!   target/release/examples/step_instructions
//! callgrind_annotate --inclusive=yes step.out | grep step_instructions::
//! ```
//!
//! Each part runs [`CALLS`] times, so its inclusive count divided by [`CALLS`] is its cost per
//! step: `kinematics`, `rows` (assembling J^S and b^S), `solve` (the flight's solve with its
//! reciprocal condition), `recursion`; `step` is the whole step as the bench times it and
//! `step_exact_rcond` the step with the exact 1/κ₁ (the baseline kept in the bench).

use std::hint::black_box;

use dynamics::arl::{ARL_CAPACITY, ArlParams, ArlRobot};
use dynamics::jacobian::{AugmentedJacobian, DEFAULT_MIN_RCOND};
use dynamics::model::BaseJoint;
use dynamics::rows::Objective;
use dynamics::{Kinematics, Model, SVector, inverse_dynamics};

type Arl = SVector<f64, ARL_CAPACITY>;

/// Calls of each part.
const CALLS: usize = 1000;

/// SplitMix64, as in the bench.
struct Seeded(u64);

impl Seeded {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn vec(&mut self, n: usize, scale: f64) -> Arl {
        let mut v = Arl::zeros();
        for i in 0..n {
            v[i] = scale * (2.0 * self.unit() - 1.0);
        }
        v
    }
}

#[inline(never)]
fn kinematics(m: &Model<ARL_CAPACITY>, q: &Arl, u: &Arl) -> Kinematics<ARL_CAPACITY> {
    Kinematics::new(m, q, u)
}

#[inline(never)]
fn rows(
    m: &Model<ARL_CAPACITY>,
    k: &Kinematics<ARL_CAPACITY>,
    objectives: &[Objective],
    js: &mut AugmentedJacobian<ARL_CAPACITY>,
) -> f64 {
    js.assemble_in(m, k, objectives).unwrap();
    js.bias[0]
}

#[inline(never)]
fn solve(js: &AugmentedJacobian<ARL_CAPACITY>, targets: &Arl) -> Arl {
    js.solve(targets).unwrap()
}

#[inline(never)]
fn solve_exact_rcond(js: &AugmentedJacobian<ARL_CAPACITY>, targets: &Arl) -> (Arl, f64) {
    js.solve_with_rcond(targets, DEFAULT_MIN_RCOND).unwrap()
}

#[inline(never)]
fn recursion(m: &Model<ARL_CAPACITY>, k: &Kinematics<ARL_CAPACITY>, udot: &Arl) -> Arl {
    inverse_dynamics(m, k, udot, &[]).tau
}

#[inline(never)]
fn step(m: &Model<ARL_CAPACITY>, objectives: &[Objective], q: &Arl, u: &Arl, t: &Arl) -> Arl {
    let k = Kinematics::new(m, q, u);
    let mut js = AugmentedJacobian::empty();
    js.assemble_in(m, &k, objectives).unwrap();
    let ud = js.solve(t).unwrap();
    inverse_dynamics(m, &k, &ud, &[]).tau
}

#[inline(never)]
fn step_exact_rcond(
    m: &Model<ARL_CAPACITY>,
    objectives: &[Objective],
    q: &Arl,
    u: &Arl,
    t: &Arl,
) -> Arl {
    let k = Kinematics::new(m, q, u);
    let mut js = AugmentedJacobian::empty();
    js.assemble_in(m, &k, objectives).unwrap();
    let (ud, _) = js.solve_with_rcond(t, DEFAULT_MIN_RCOND).unwrap();
    inverse_dynamics(m, &k, &ud, &[]).tau
}

fn main() {
    let mut rng = Seeded(7);
    let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
    let m = &robot.model;
    let n = m.dofs();
    let mut q = rng.vec(n, 1.0);
    q[4] = 1.1;
    q[6] = -1.1;
    let u = rng.vec(n, 0.5);
    let _udot = rng.vec(n, 1.0);
    let objectives = robot.objectives();
    let objectives = objectives.as_slice();
    let targets = rng.vec(4, 0.2);

    // `time [part]`: wall times instead (of one part, or of each), each the least mean over
    // repeated batches (ns).
    if std::env::args().nth(1).as_deref() == Some("time") {
        let only = std::env::args().nth(2);
        let k = Kinematics::new(m, &q, &u);
        let js = AugmentedJacobian::assemble(m, &k, objectives).unwrap();
        let ud = js.solve(&targets).unwrap();
        let time = |part: &str, f: &mut dyn FnMut() -> f64| {
            if only.as_deref().is_some_and(|o| o != part) {
                return;
            }
            let mut best = f64::INFINITY;
            for _ in 0..40 {
                let start = std::time::Instant::now();
                for _ in 0..20_000 {
                    black_box(f());
                }
                best = best.min(start.elapsed().as_secs_f64() * 1e9 / 20_000.0);
            }
            println!("{part:<12} {best:7.1} ns");
        };
        time("kinematics", &mut || {
            kinematics(m, black_box(&q), black_box(&u)).system_com.x
        });
        let mut out = AugmentedJacobian::empty();
        time("rows", &mut || rows(m, black_box(&k), objectives, &mut out));
        time("solve", &mut || {
            solve(black_box(&js), black_box(&targets))[0]
        });
        time("recursion", &mut || {
            recursion(m, black_box(&k), black_box(&ud))[3]
        });
        time("step", &mut || {
            step(
                m,
                objectives,
                black_box(&q),
                black_box(&u),
                black_box(&targets),
            )[3]
        });
        println!("(each the least of 40 means of 20 000 calls)");
        return;
    }
    // A part's name as the argument runs that part alone (its lines then annotate alone).
    let only = std::env::args().nth(1);
    let runs = |part: &str| only.as_deref().is_none_or(|o| o == part);
    let calls = |part: &str| if runs(part) { CALLS } else { 0 };
    let mut sum = 0.0;
    for _ in 0..calls("kinematics") {
        let k = kinematics(m, black_box(&q), black_box(&u));
        sum += k.system_com.x;
    }
    let k = Kinematics::new(m, &q, &u);
    let mut out = AugmentedJacobian::empty();
    for _ in 0..calls("rows") {
        sum += rows(m, black_box(&k), objectives, &mut out);
    }
    let js = AugmentedJacobian::assemble(m, &k, objectives).unwrap();
    for _ in 0..calls("solve") {
        sum += solve(black_box(&js), black_box(&targets))[0];
    }
    for _ in 0..calls("solve_exact_rcond") {
        sum += solve_exact_rcond(black_box(&js), black_box(&targets)).1;
    }
    let ud = js.solve(&targets).unwrap();
    for _ in 0..calls("recursion") {
        sum += recursion(m, black_box(&k), black_box(&ud))[3];
    }
    let mut last = step(m, objectives, &q, &u, &targets);
    for _ in 0..calls("step") {
        last = step(
            m,
            objectives,
            black_box(&q),
            black_box(&u),
            black_box(&targets),
        );
    }
    for _ in 0..calls("step_exact_rcond") {
        sum += step_exact_rcond(
            m,
            objectives,
            black_box(&q),
            black_box(&u),
            black_box(&targets),
        )[3];
    }
    // The bits, to compare builds: a cut that keeps the arithmetic keeps them.
    let bits: Vec<String> = last
        .iter()
        .map(|t| format!("{:016x}", t.to_bits()))
        .collect();
    println!("τ = {:?}\nbits {}", last.as_slice(), bits.join(" "));
    println!("{CALLS} calls of each part run (checksum {sum:e})");
}
