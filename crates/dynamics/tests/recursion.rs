//! The O(n) recursion against the mass-matrix method (paper §4), and M against Kane's sum.

mod common;

use common::*;
use dynamics::linalg::Cholesky;
use dynamics::mass_matrix::{bias_forces, mass_matrix, mass_matrix_method};
use dynamics::model::Model;
use dynamics::rows::{ExternalLoad, Objective, write_objective};
use dynamics::{Kinematics, SMatrix, SVector, Vector2, inverse_dynamics};
use proptest::collection::vec;
use proptest::prop_assert;

/// M = Σ (mⁱ J_vⁱᵀ J_vⁱ + Iⁱ J_ωⁱᵀ J_ωⁱ) from the rows of every centre of mass: a third route to M,
/// through neither the recursion nor the composite bodies.
fn kane_mass_matrix<const N: usize>(model: &Model<N>, k: &Kinematics<N>) -> SMatrix<f64, N, N> {
    let n = model.dofs();
    let mut m = SMatrix::<f64, N, N>::zeros();
    for (i, b) in model.bodies().iter().enumerate() {
        let mut jv = SMatrix::<f64, N, N>::zeros();
        let mut bias = SVector::<f64, N>::zeros();
        write_objective(
            model,
            k,
            Objective::BodyAngularAcceleration(i),
            0,
            &mut jv,
            &mut bias,
        )
        .unwrap();
        for r in 0..n {
            for c in 0..n {
                m[(r, c)] += b.inertial.inertia * jv[(0, r)] * jv[(0, c)];
            }
        }
        let com = k.com[i];
        k.for_each_partial(model, i, &com, |r, vr, _| {
            k.for_each_partial(model, i, &com, |c, vc, _| {
                m[(r, c)] += b.inertial.mass * vr.dot(&vc);
            });
        });
    }
    m
}

fn loads<const N: usize>(model: &Model<N>, k: &Kinematics<N>, d: &mut Draws) -> [ExternalLoad; 3] {
    core::array::from_fn(|_| {
        let body = (d.next(0.0, model.n_bodies() as f64) as usize).min(model.n_bodies() - 1);
        ExternalLoad {
            body,
            point: k.origin[body] + Vector2::new(d.next(-0.3, 0.3), d.next(-0.3, 0.3)),
            force: Vector2::new(d.next(-5.0, 5.0), d.next(-5.0, 5.0)),
            torque: d.next(-1.0, 1.0),
        }
    })
}

/// Worst relative differences: (recursion vs M u̇ + C − Q, CRBA M vs Kane M, M asymmetry).
fn compare<const N: usize>(model: &Model<N>, d: &mut Draws) -> (f64, f64, f64, bool) {
    let n = model.dofs();
    let q = random_vec(n, 1.5, d);
    let u = random_vec(n, 1.5, d);
    let udot = random_vec(n, 3.0, d);
    let k = Kinematics::new(model, &q, &u);
    let ext = loads(model, &k, d);
    let rnea = inverse_dynamics(model, &k, &udot, &ext).tau;
    let mm = mass_matrix_method(model, &k, &udot, &ext);
    let e_tau = rel_diff(&rnea, &mm, n, 1e-9);
    let m = mass_matrix(model, &k);
    let kane = kane_mass_matrix(model, &k);
    let (mut num, mut den, mut asym) = (0.0f64, 0.0f64, 0.0f64);
    for r in 0..n {
        for c in 0..n {
            num = num.max((m[(r, c)] - kane[(r, c)]).abs());
            den = den.max(kane[(r, c)].abs());
            asym = asym.max((m[(r, c)] - m[(c, r)]).abs());
        }
    }
    let pd = Cholesky::new(&m, n).is_ok();
    (e_tau, num / den, asym / den, pd)
}

macro_rules! chain_case {
    ($name:ident, $links:expr) => {
        #[test]
        fn $name() {
            const N: usize = $links + 3;
            let worst = std::cell::Cell::new(0.0f64);
            runner(24, 0x5EED + $links)
                .run(&vec(0.0..1.0f64, 16 * N), |unit| {
                    let mut d = Draws::new(&unit);
                    let model = random_chain::<N>($links, &mut d);
                    let (e_tau, e_m, asym, pd) = compare(&model, &mut d);
                    worst.set(worst.get().max(e_tau));
                    prop_assert!(e_tau <= 1e-10, "recursion vs M u̇ + C: {e_tau:e}");
                    prop_assert!(e_m <= 1e-12, "CRBA vs Kane mass matrix: {e_m:e}");
                    prop_assert!(asym == 0.0 && pd, "M symmetric positive definite");
                    Ok(())
                })
                .unwrap();
            println!(
                "{} links: worst relative difference {:.2e}",
                $links,
                worst.get()
            );
        }
    };
}

chain_case!(chain_of_2_links, 2);
chain_case!(chain_of_3_links, 3);
chain_case!(chain_of_8_links, 8);
chain_case!(chain_of_16_links, 16);
chain_case!(chain_of_33_links, 33);
chain_case!(chain_of_64_links, 64);

#[test]
fn arl_recursion_matches_mass_matrix_method() {
    let worst = std::cell::Cell::new(0.0f64);
    runner(256, 0xA7)
        .run(&vec(0.0..1.0f64, 64), |unit| {
            let mut d = Draws::new(&unit);
            let mut robot = arl();
            if d.next(0.0, 1.0) < 0.5 {
                robot.grasp(0, 1, &object()).unwrap();
            }
            let (e_tau, e_m, asym, pd) = compare(&robot.model, &mut d);
            worst.set(worst.get().max(e_tau));
            prop_assert!(e_tau <= 1e-10, "recursion vs M u̇ + C: {e_tau:e}");
            prop_assert!(e_m <= 1e-12, "CRBA vs Kane mass matrix: {e_m:e}");
            prop_assert!(asym == 0.0 && pd, "M symmetric positive definite");
            Ok(())
        })
        .unwrap();
    println!("ARL: worst relative difference {:.2e}", worst.get());
}

#[test]
fn arl_mass_matrix_eigenvalues_are_positive() {
    let robot = arl();
    let mut d_unit = [0.0; 16];
    for (i, v) in d_unit.iter_mut().enumerate() {
        *v = (i as f64 * 0.618_033_988_75).fract();
    }
    let mut d = Draws::new(&d_unit);
    let n = robot.model.dofs();
    let q: Arl = random_vec(n, 1.0, &mut d);
    let k = Kinematics::new(&robot.model, &q, &Arl::zeros());
    let m = mass_matrix(&robot.model, &k);
    let m7 = m.fixed_view::<7, 7>(0, 0).into_owned();
    let eig = m7.symmetric_eigenvalues();
    assert!(eig.iter().all(|&e| e > 0.0), "{eig}");
    // Zero speeds: no velocity-product forces.
    assert_eq!(bias_forces(&robot.model, &k).norm(), 0.0);
}
