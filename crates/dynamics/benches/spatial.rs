//! The spatial O(n) recursion against the mass-matrix method in the same run: a 7-DoF arm on a
//! fixed pedestal, the 20-DoF dual-arm free flyer, its whole computed-torque step (kinematics,
//! rows, solve, recursion), and serial chains of 8 to 128 bodies for the per-body cost.
//! Inputs are seeded.
//!
//! `cargo bench -p dynamics --bench spatial`

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use dynamics::spatial::freeflyer::{DualArmFreeFlyer, FREE_FLYER_CAPACITY, fixed_arm};
use dynamics::spatial::rows::{SpatialObjective, spatial_augmented_jacobian};
use dynamics::spatial::{
    Joint, SpatialBase, SpatialBody, SpatialInertial, SpatialKinematics, SpatialModel,
    SpatialState, spatial_inverse_dynamics, spatial_mass_matrix_method,
};
use nalgebra::{Isometry3, SVector, Vector3};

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

    fn fill<const N: usize>(
        &mut self,
        s: &mut SpatialState<N>,
        udot: &mut SVector<f64, N>,
        n: usize,
    ) {
        for k in 0..n {
            if k >= 6 {
                s.q[k] += 0.3 * (2.0 * self.unit() - 1.0);
            }
            s.u[k] = 0.5 * (2.0 * self.unit() - 1.0);
            udot[k] = 2.0 * self.unit() - 1.0;
        }
    }
}

fn pair<const N: usize>(
    c: &mut Criterion,
    group: &str,
    m: &SpatialModel<N>,
    s: &SpatialState<N>,
    udot: &SVector<f64, N>,
) {
    let k = SpatialKinematics::new(m, s);
    let mut g = c.benchmark_group(group);
    g.bench_function("recursion", |b| {
        b.iter(|| spatial_inverse_dynamics(black_box(m), black_box(&k), black_box(udot), &[]).tau)
    });
    g.bench_function("mass_matrix", |b| {
        b.iter(|| spatial_mass_matrix_method(black_box(m), black_box(&k), black_box(udot), &[]))
    });
    g.finish();
}

fn arm_and_free_flyer(c: &mut Criterion) {
    let mut rng = Seeded(26);
    let (arm, _) = fixed_arm::<8>().unwrap();
    let mut s = SpatialState::<8>::at_rest(Isometry3::identity());
    let mut udot = SVector::<f64, 8>::zeros();
    rng.fill(&mut s, &mut udot, 7);
    pair(c, "spatial_arm7_fixed", &arm, &s, &udot);

    let ff = DualArmFreeFlyer::new().unwrap();
    let mut s = DualArmFreeFlyer::bent();
    let mut udot = SVector::<f64, FREE_FLYER_CAPACITY>::zeros();
    rng.fill(&mut s, &mut udot, 20);
    pair(c, "spatial_free_flyer20", &ff.model, &s, &udot);

    // The whole computed-torque step: kinematics, 20 rows, LU solve with its condition number,
    // then the torques by the recursion or by the mass-matrix method.
    let objectives = [
        SpatialObjective::FrameAcceleration(ff.tips[0]),
        SpatialObjective::FrameAcceleration(ff.tips[1]),
        SpatialObjective::LinearMomentumRate,
        SpatialObjective::AngularMomentumRate,
        SpatialObjective::SpeedRate(ff.arm_speeds[0] + 2),
        SpatialObjective::SpeedRate(ff.arm_speeds[1] + 2),
    ];
    let mut target = SVector::<f64, FREE_FLYER_CAPACITY>::zeros();
    for r in 0..12 {
        target[r] = 2.0 * rng.unit() - 1.0;
    }
    let m = &ff.model;
    // The step's parts, to see where its time goes.
    let mut g = c.benchmark_group("spatial_free_flyer20_parts");
    g.bench_function("kinematics", |b| {
        b.iter(|| SpatialKinematics::new(black_box(m), black_box(&s)))
    });
    let k = SpatialKinematics::new(m, &s);
    g.bench_function("rows", |b| {
        b.iter(|| spatial_augmented_jacobian(black_box(m), black_box(&k), &objectives).unwrap())
    });
    let js = spatial_augmented_jacobian(m, &k, &objectives).unwrap();
    g.bench_function("solve", |b| {
        b.iter(|| black_box(&js).solve(black_box(&target)).unwrap())
    });
    g.finish();
    let mut g = c.benchmark_group("spatial_free_flyer20_step");
    g.bench_function("recursion", |b| {
        b.iter(|| {
            let k = SpatialKinematics::new(black_box(m), black_box(&s));
            let js = spatial_augmented_jacobian(m, &k, &objectives).unwrap();
            let udot = js.solve(black_box(&target)).unwrap();
            spatial_inverse_dynamics(m, &k, &udot, &[]).tau
        })
    });
    g.bench_function("mass_matrix", |b| {
        b.iter(|| {
            let k = SpatialKinematics::new(black_box(m), black_box(&s));
            let js = spatial_augmented_jacobian(m, &k, &objectives).unwrap();
            let udot = js.solve(black_box(&target)).unwrap();
            spatial_mass_matrix_method(m, &k, &udot, &[])
        })
    });
    g.finish();
}

/// A serial chain of `n` bodies on a free base, axes cycling x, y, z.
fn chain<const N: usize>(n: usize) -> SpatialModel<N> {
    let link = SpatialInertial::new(
        1.0,
        Vector3::new(0.0, 0.0, 0.1),
        Vector3::new(0.01, 0.01, 0.005),
    );
    let mut m = SpatialModel::<N>::new(SpatialBase::Free, link).unwrap();
    let axes = [Vector3::x(), Vector3::y(), Vector3::z()];
    for i in 1..n {
        m.add_body(SpatialBody {
            parent: i - 1,
            joint: Joint::revolute(Isometry3::translation(0.0, 0.0, 0.2), axes[i % 3]),
            inertial: link,
        })
        .unwrap();
    }
    m
}

fn scaling_one<const N: usize>(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    n: usize,
    rng: &mut Seeded,
) {
    scaling_at::<N>(g, n, &n.to_string(), rng);
}

/// As [`scaling_one`], named `label`: the same chain at a larger capacity tells the cost of the
/// capacity (the fixed arrays' cache footprint) from that of the bodies.
fn scaling_at<const N: usize>(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    n: usize,
    label: &str,
    rng: &mut Seeded,
) {
    let m = chain::<N>(n);
    let mut s = SpatialState::<N>::at_rest(Isometry3::identity());
    let mut udot = SVector::<f64, N>::zeros();
    rng.fill(&mut s, &mut udot, m.dofs());
    let k = SpatialKinematics::new(&m, &s);
    g.bench_with_input(BenchmarkId::new("recursion", label), &n, |b, _| {
        b.iter(|| spatial_inverse_dynamics(black_box(&m), black_box(&k), black_box(&udot), &[]).tau)
    });
    g.bench_with_input(BenchmarkId::new("mass_matrix", label), &n, |b, _| {
        b.iter(|| spatial_mass_matrix_method(black_box(&m), black_box(&k), black_box(&udot), &[]))
    });
}

fn scaling(c: &mut Criterion) {
    let mut rng = Seeded(64);
    let mut g = c.benchmark_group("spatial_chain");
    scaling_one::<13>(&mut g, 8, &mut rng);
    scaling_one::<21>(&mut g, 16, &mut rng);
    scaling_one::<37>(&mut g, 32, &mut rng);
    scaling_one::<69>(&mut g, 64, &mut rng);
    scaling_one::<133>(&mut g, 128, &mut rng);
    // 64 bodies at the capacity of 128, and 128 at twice that.
    scaling_at::<133>(&mut g, 64, "64_at_capacity_133", &mut rng);
    scaling_at::<261>(&mut g, 128, "128_at_capacity_261", &mut rng);
    g.finish();
}

criterion_group!(benches, arm_and_free_flyer, scaling);
criterion_main!(benches);
