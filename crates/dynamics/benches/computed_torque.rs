//! Cost of the paper's O(n) recursion against the mass-matrix method, and of a whole
//! computed-torque step, on the ARL robot and on serial chains. Inputs are seeded.
//!
//! `cargo bench -p dynamics --bench computed_torque`

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use dynamics::arl::{ARL_CAPACITY, ArlParams, ArlRobot, ObjectParams};
use dynamics::inverse::closed_chain_inverse_dynamics;
use dynamics::jacobian::AugmentedJacobian;
use dynamics::model::{BaseJoint, Body, Inertial, Model};
use dynamics::rows::momentum_rates;
use dynamics::{ExternalLoad, Kinematics, SVector, Vector2, inverse_dynamics, mass_matrix_method};

type Arl = SVector<f64, ARL_CAPACITY>;

/// SplitMix64: a fixed, dependency-free stream of inputs.
struct Seeded(u64);

impl Seeded {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn vec<const N: usize>(&mut self, n: usize, scale: f64) -> SVector<f64, N> {
        let mut v = SVector::<f64, N>::zeros();
        for i in 0..n {
            v[i] = scale * (2.0 * self.unit() - 1.0);
        }
        v
    }
}

fn arl_benches(c: &mut Criterion) {
    let mut rng = Seeded(7);
    let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
    let m = &robot.model;
    let n = m.dofs();
    let mut q: Arl = rng.vec(n, 1.0);
    q[4] = 1.1;
    q[6] = -1.1;
    let u: Arl = rng.vec(n, 0.5);
    let udot: Arl = rng.vec(n, 1.0);
    let mut g = c.benchmark_group("arl7");
    g.bench_function("rnea", |b| {
        b.iter(|| {
            let k = Kinematics::new(m, black_box(&q), black_box(&u));
            inverse_dynamics(m, &k, black_box(&udot), &[]).tau
        })
    });
    g.bench_function("mass_matrix_method", |b| {
        b.iter(|| {
            let k = Kinematics::new(m, black_box(&q), black_box(&u));
            mass_matrix_method(m, &k, black_box(&udot), &[])
        })
    });
    let objectives = robot.objectives();
    let targets: Arl = rng.vec(4, 0.2);
    g.bench_function("computed_torque_step", |b| {
        b.iter(|| {
            let k = Kinematics::new(m, black_box(&q), black_box(&u));
            let mut js = AugmentedJacobian::empty();
            js.assemble_in(m, &k, objectives.as_slice()).unwrap();
            let ud = js.solve(black_box(&targets)).unwrap();
            inverse_dynamics(m, &k, &ud, &[]).tau
        })
    });
    // The baseline in the same run: the step with the exact 1/κ₁ every time (what `solve` did
    // before it decided on the bound, and what the flight's arm law did until it reported the
    // figure the decision was made on).
    g.bench_function("computed_torque_step_exact_rcond", |b| {
        b.iter(|| {
            let k = Kinematics::new(m, black_box(&q), black_box(&u));
            let mut js = AugmentedJacobian::empty();
            js.assemble_in(m, &k, objectives.as_slice()).unwrap();
            let (ud, _) = js
                .solve_with_rcond(black_box(&targets), dynamics::jacobian::DEFAULT_MIN_RCOND)
                .unwrap();
            inverse_dynamics(m, &k, &ud, &[]).tau
        })
    });

    // Two arms on one object, chain cut at arm 1's grasp, with a squeeze.
    let mut closed = robot.clone();
    let object = ObjectParams {
        inertial: Inertial {
            mass: 3.0,
            com: Vector2::zeros(),
            inertia: 0.03,
        },
        cups: [Vector2::new(-0.15, 0.0), Vector2::new(0.15, 0.0)],
    };
    closed.grasp(0, 0, &object).unwrap();
    closed.close_chain().unwrap();
    let cut = closed.chain_cut().unwrap();
    // A pose need not close exactly for timing; the arithmetic is the same.
    let qc: Arl = rng.vec(8, 1.0);
    let uc: Arl = rng.vec(8, 0.3);
    let objectives = closed.objectives();
    let targets: Arl = rng.vec(3, 0.2);
    let cm = &closed.model;
    g.bench_function("closed_chain_step", |b| {
        b.iter(|| {
            let k = Kinematics::new(cm, black_box(&qc), black_box(&uc));
            let jet = ExternalLoad::at_point(cm, &k, closed.thrusters[0], Vector2::new(1.0, 0.0))
                .unwrap();
            let loads = [jet];
            let (ld, hd) = momentum_rates(&k, &loads);
            let mut t = *black_box(&targets);
            t[3] = ld.x;
            t[4] = ld.y;
            t[5] = hd;
            let mut js = AugmentedJacobian::empty();
            js.assemble_in(cm, &k, objectives.as_slice()).unwrap();
            let ud = js.solve(&t).unwrap();
            closed_chain_inverse_dynamics(cm, &k, &ud, &loads, &cut, 5.0)
                .unwrap()
                .internal_force
        })
    });
    g.finish();
}

fn chain<const N: usize>(links: usize, rng: &mut Seeded) -> Model<N> {
    let base = Inertial {
        mass: 40.0,
        com: Vector2::zeros(),
        inertia: 1.3,
    };
    let mut m = Model::<N>::new(BaseJoint::Free, base).unwrap();
    let mut parent = 0;
    for _ in 0..links {
        let len = 0.1 + 0.3 * rng.unit();
        parent = m
            .add_body(Body {
                parent,
                joint: Vector2::new(len, 0.0),
                joint_offset: 0.0,
                inertial: Inertial {
                    mass: 0.5 + rng.unit(),
                    com: Vector2::new(0.5 * len, 0.0),
                    inertia: 0.01,
                },
            })
            .unwrap();
    }
    m
}

fn chain_case<const N: usize>(c: &mut Criterion, links: usize) {
    let mut rng = Seeded(links as u64);
    let m = chain::<N>(links, &mut rng);
    let n = m.dofs();
    let q: SVector<f64, N> = rng.vec(n, 0.5);
    let u: SVector<f64, N> = rng.vec(n, 0.5);
    let udot: SVector<f64, N> = rng.vec(n, 1.0);
    c.benchmark_group("chain_rnea").bench_with_input(
        BenchmarkId::from_parameter(links),
        &links,
        |b, _| {
            b.iter(|| {
                let k = Kinematics::new(&m, black_box(&q), black_box(&u));
                inverse_dynamics(&m, &k, black_box(&udot), &[]).tau
            })
        },
    );
    c.benchmark_group("chain_mass_matrix").bench_with_input(
        BenchmarkId::from_parameter(links),
        &links,
        |b, _| {
            b.iter(|| {
                let k = Kinematics::new(&m, black_box(&q), black_box(&u));
                mass_matrix_method(&m, &k, black_box(&udot), &[])
            })
        },
    );
}

fn chain_benches(c: &mut Criterion) {
    chain_case::<5>(c, 2);
    chain_case::<7>(c, 4);
    chain_case::<11>(c, 8);
    chain_case::<19>(c, 16);
    chain_case::<35>(c, 32);
    chain_case::<67>(c, 64);
    chain_case::<131>(c, 128);
}

criterion_group!(benches, arl_benches, chain_benches);
criterion_main!(benches);
