//! Rows against finite differences and direct sums (paper §2).

mod common;

use common::*;
use dynamics::jacobian::AugmentedJacobian;
use dynamics::model::Model;
use dynamics::rows::Objective;
use dynamics::{Kinematics, SVector};
use proptest::collection::vec;
use proptest::prop_assert;

/// The quantity a row set is the rate of, evaluated directly: point velocity, body angular
/// velocity, L, H, or a closure velocity.
fn direct_rate<const N: usize>(model: &Model<N>, k: &Kinematics<N>, o: Objective) -> [f64; 3] {
    let omega_of = |b: usize| k.omega[b];
    match o {
        Objective::PointAcceleration(p) => {
            let v = k.point_velocity(model, p).unwrap();
            [v.x, v.y, 0.0]
        }
        Objective::BodyAngularAcceleration(b) => [omega_of(b), 0.0, 0.0],
        Objective::LinearMomentumRate => {
            let l = k.linear_momentum();
            [l.x, l.y, 0.0]
        }
        Objective::AngularMomentumRate => [k.central_angular_momentum(model), 0.0, 0.0],
        Objective::PinClosure(a, b) | Objective::RigidClosure(a, b) => {
            let va = k.point_velocity(model, a).unwrap();
            let vb = k.point_velocity(model, b).unwrap();
            let wa = omega_of(model.point(a).unwrap().body);
            let wb = omega_of(model.point(b).unwrap().body);
            [va.x - vb.x, va.y - vb.y, wa - wb]
        }
    }
}

/// Position-level quantity whose time derivative is the velocity-level one, where one exists.
fn position_of<const N: usize>(
    model: &Model<N>,
    k: &Kinematics<N>,
    o: Objective,
) -> Option<[f64; 3]> {
    match o {
        Objective::PointAcceleration(p) => {
            let r = k.point_position(model, p).unwrap();
            Some([r.x, r.y, 0.0])
        }
        Objective::BodyAngularAcceleration(b) => Some([k.angle[b], 0.0, 0.0]),
        Objective::PinClosure(a, b) | Objective::RigidClosure(a, b) => {
            let ra = k.point_position(model, a).unwrap();
            let rb = k.point_position(model, b).unwrap();
            let ta = k.angle[model.point(a).unwrap().body];
            let tb = k.angle[model.point(b).unwrap().body];
            Some([ra.x - rb.x, ra.y - rb.y, ta - tb])
        }
        // L and H are not rates of a coordinate function.
        _ => None,
    }
}

/// J against central differences of positions (J u = d/dt position) and J u̇ + b against central
/// differences of the velocity-level quantity along (q ± h u, u ± h u̇).
fn check_rows<const N: usize>(
    model: &Model<N>,
    objectives: &[Objective],
    q: &SVector<f64, N>,
    u: &SVector<f64, N>,
    udot: &SVector<f64, N>,
) -> f64 {
    let h = 1e-5;
    let k = Kinematics::new(model, q, u);
    let js = AugmentedJacobian::assemble(model, &k, objectives).unwrap();
    let mut worst = 0.0f64;
    let mut row = 0;
    for &o in objectives {
        let rows = o.rows();
        // Velocity level: J u.
        let mut ju = [0.0; 3];
        let mut a = [0.0; 3];
        for r in 0..rows {
            for c in 0..model.dofs() {
                ju[r] += js.j[(row + r, c)] * u[c];
                a[r] += js.j[(row + r, c)] * udot[c];
            }
            a[r] += js.bias[row + r];
        }
        let direct = direct_rate(model, &k, o);
        let kp = Kinematics::new(model, &(q + u * h), &(u + udot * h));
        let km = Kinematics::new(model, &(q - u * h), &(u - udot * h));
        let vp = direct_rate(model, &kp, o);
        let vm = direct_rate(model, &km, o);
        let pp = position_of(model, &kp, o);
        let pm = position_of(model, &km, o);
        for r in 0..rows {
            let scale_v = direct[r].abs().max(1.0);
            // The direct velocity equals J u (to rounding: same kinematics, different sums).
            worst = worst.max((ju[r] - direct[r]).abs() / scale_v);
            if let (Some(pp), Some(pm)) = (pp, pm) {
                let fd = (pp[r] - pm[r]) / (2.0 * h);
                worst = worst.max((ju[r] - fd).abs() / scale_v);
            }
            let fd_a = (vp[r] - vm[r]) / (2.0 * h);
            worst = worst.max((a[r] - fd_a).abs() / fd_a.abs().max(a[r].abs()).max(1.0));
        }
        row += rows;
    }
    worst
}

#[test]
fn arl_rows_match_finite_differences() {
    let worst = std::cell::Cell::new(0.0f64);
    runner(64, 0xA11)
        .run(&vec(0.0..1.0f64, 32), |unit| {
            let mut d = Draws::new(&unit);
            let mut robot = arl();
            robot.grasp(0, 0, &object()).unwrap();
            let n = robot.model.dofs();
            let q: Arl = random_vec(n, 1.2, &mut d);
            let u: Arl = random_vec(n, 1.5, &mut d);
            let udot: Arl = random_vec(n, 2.0, &mut d);
            let (body, reference, cups) = robot.held_object().unwrap();
            let all = [
                Objective::PointAcceleration(robot.tips[0]),
                Objective::PointAcceleration(robot.tips[1]),
                Objective::PointAcceleration(reference),
                Objective::BodyAngularAcceleration(body),
                Objective::LinearMomentumRate,
                Objective::AngularMomentumRate,
                Objective::RigidClosure(robot.tips[1], cups[1]),
            ];
            // 13 rows do not fit in the 8-row buffer: check in two batches.
            let e1 = check_rows(&robot.model, &all[..4], &q, &u, &udot);
            let e2 = check_rows(&robot.model, &all[4..], &q, &u, &udot);
            let e = e1.max(e2);
            worst.set(worst.get().max(e));
            prop_assert!(e <= 1e-7, "relative error {e:e}");
            Ok(())
        })
        .unwrap();
    println!(
        "ARL rows vs central differences: worst relative error {:.2e}",
        worst.get()
    );
}

#[test]
fn chain_rows_match_finite_differences() {
    runner(16, 0xC4A1)
        .run(&vec(0.0..1.0f64, 256), |unit| {
            let mut d = Draws::new(&unit);
            let model = random_chain::<12>(9, &mut d);
            let n = model.dofs();
            let q = random_vec(n, 1.0, &mut d);
            let u = random_vec(n, 1.0, &mut d);
            let udot = random_vec(n, 1.0, &mut d);
            let tip = model.point_by_name("tip").unwrap();
            let objs = [
                Objective::PointAcceleration(tip),
                Objective::BodyAngularAcceleration(5),
                Objective::LinearMomentumRate,
                Objective::AngularMomentumRate,
            ];
            let e = check_rows(&model, &objs, &q, &u, &udot);
            prop_assert!(e <= 1e-7, "relative error {e:e}");
            Ok(())
        })
        .unwrap();
}

#[test]
fn momentum_rows_equal_direct_sums() {
    let worst = std::cell::Cell::new(0.0f64);
    runner(128, 0x4D)
        .run(&vec(0.0..1.0f64, 32), |unit| {
            let mut d = Draws::new(&unit);
            let mut robot = arl();
            if d.next(0.0, 1.0) < 0.5 {
                robot.grasp(1, 1, &object()).unwrap();
            }
            let m = &robot.model;
            let n = m.dofs();
            let q: Arl = random_vec(n, 2.0, &mut d);
            let u: Arl = random_vec(n, 2.0, &mut d);
            let k = Kinematics::new(m, &q, &u);
            let js = AugmentedJacobian::assemble(
                m,
                &k,
                &[
                    Objective::LinearMomentumRate,
                    Objective::AngularMomentumRate,
                ],
            )
            .unwrap();
            // Σ m v and Σ (I ω + m (r − r_cm) × v), body by body, without the rows' machinery.
            let (mut lx, mut ly, mut h) = (0.0, 0.0, 0.0);
            for (i, b) in m.bodies().iter().enumerate() {
                let mi = b.inertial.mass;
                lx += mi * k.v_com[i].x;
                ly += mi * k.v_com[i].y;
                let r = k.com[i] - k.system_com;
                h += b.inertial.inertia * k.omega[i]
                    + mi * (r.x * k.v_com[i].y - r.y * k.v_com[i].x);
            }
            let mut ju = [0.0; 3];
            for (r, v) in ju.iter_mut().enumerate() {
                for c in 0..n {
                    *v += js.j[(r, c)] * u[c];
                }
            }
            let scale = lx.abs().max(ly.abs()).max(h.abs()).max(1.0);
            let e = [(ju[0] - lx).abs(), (ju[1] - ly).abs(), (ju[2] - h).abs()]
                .into_iter()
                .fold(0.0, f64::max)
                / scale;
            worst.set(worst.get().max(e));
            prop_assert!(e <= 1e-12, "relative error {e:e}");
            Ok(())
        })
        .unwrap();
    println!(
        "J^L u, J^H u vs direct sums: worst relative error {:.2e}",
        worst.get()
    );
}

/// `solve_with`, which decides on the O(n²) bound when it clears the limit by `BOUND_MARGIN`, gives
/// `solve_with_rcond`'s decision and u̇ to the bit on the ARL robot's J^S, free and holding an
/// object, from relaxed to stretched arms, at limits around the figures met; and
/// `solve_with_conditioning` the same u̇ with the figure it decided on.
#[test]
fn solve_on_the_bound_decides_as_the_exact_condition_does() {
    use dynamics::SolveError;
    use dynamics::arl::ARL_CAPACITY;
    use dynamics::jacobian::BOUND_MARGIN;
    let robots = free_and_holding();
    let (mut on_bound, mut exact, mut refused) = (0, 0, 0);
    let mut loosest = 1.0f64;
    let mut draw = splitmix(0x2026);
    for case in 0..3000 {
        let robot = &robots[case % 2];
        let m = &robot.model;
        let n = m.dofs();
        let mut q = SVector::<f64, ARL_CAPACITY>::zeros();
        let mut u = SVector::<f64, ARL_CAPACITY>::zeros();
        let mut t = SVector::<f64, ARL_CAPACITY>::zeros();
        for i in 0..n {
            q[i] = 4.0 * draw() - 2.0;
            u[i] = 2.0 * draw() - 1.0;
            t[i] = 2.0 * draw() - 1.0;
        }
        // Elbows (coordinates 4 and 6) from bent to straight, 1e-8 rad at the least.
        let bend = 10f64.powf(-8.0 * draw());
        q[4] = bend;
        q[6] = -bend * draw();
        let k = Kinematics::new(m, &q, &u);
        let js = AugmentedJacobian::assemble(m, &k, robot.objectives().as_slice()).unwrap();
        let rcond = js.rcond();
        let bound = js.rcond_bound();
        assert!(
            bound <= rcond * (1.0 + 1e-12),
            "case {case}: {bound} > {rcond}"
        );
        if bound > 0.0 {
            loosest = loosest.max(rcond / bound);
        }
        // Limits at, around and far from this matrix's own figure, and the flight's.
        let factor = 10f64.powf(4.0 * draw() - 2.0);
        for limit in [rcond * factor, rcond, 2e-3, 1e-9] {
            let a = js.solve_with(&t, limit);
            let b = js.solve_with_rcond(&t, limit);
            let c = js.solve_with_conditioning(&t, limit);
            assert_eq!(
                a.map(|x| x.map(f64::to_bits)),
                c.map(|(x, _)| x.map(f64::to_bits))
            );
            match (a, b) {
                (Ok(x), Ok((y, exact_rcond))) => {
                    for i in 0..ARL_CAPACITY {
                        assert_eq!(x[i].to_bits(), y[i].to_bits(), "case {case} u̇[{i}]");
                    }
                    // The figure decided on: the exact one, or a bound on it clearing 2 × limit.
                    let (_, d) = c.unwrap();
                    if d.exact {
                        assert_eq!(d.rcond, exact_rcond, "case {case}");
                    } else {
                        assert!(
                            d.rcond <= exact_rcond && d.rcond >= BOUND_MARGIN * limit,
                            "case {case}"
                        );
                    }
                    if BOUND_MARGIN * limit <= bound {
                        on_bound += 1;
                    } else {
                        exact += 1;
                    }
                }
                (Err(SolveError::Singular { .. }), Err(SolveError::Singular { .. })) => {
                    refused += 1
                }
                (a, b) => panic!("case {case}, limit {limit:e}: {a:?} against {b:?}"),
            }
        }
    }
    println!(
        "solve_with: {on_bound} accepted on the bound, {exact} on the exact figure, {refused} \
         refused by both; exact 1/κ₁ at most {loosest:.1} × the bound"
    );
    assert!(on_bound > 1000 && exact > 1000 && refused > 1000);
}

/// The ARL robot's free-flying J^S in station keeping's configurations (elbows bent ±0.8 to
/// ±1.5 rad, shoulders ∓0.2): the O(n²) bound clears the flight's arm-law limit (2e-3, crates/fsw
/// `CONTROL_MIN_RCOND`) by `BOUND_MARGIN`, so the flight's solve there needs no exact figure.
#[test]
fn station_keeping_clears_the_arm_laws_limit_on_the_bound() {
    use dynamics::arl::{ARL_CAPACITY, ArlParams, ArlRobot};
    use dynamics::jacobian::BOUND_MARGIN;
    use dynamics::model::BaseJoint;
    let robot = ArlRobot::new(&ArlParams::representative(), BaseJoint::Free).unwrap();
    let m = &robot.model;
    for elbow in [0.8, 1.0, 1.2, 1.5] {
        let q = SVector::<f64, ARL_CAPACITY>::from_column_slice(&[
            0.0, 0.0, 0.0, -0.2, -elbow, 0.2, elbow, 0.0,
        ]);
        let k = Kinematics::new(m, &q, &SVector::zeros());
        let js = AugmentedJacobian::assemble(m, &k, robot.objectives().as_slice()).unwrap();
        let (exact, bound) = (js.rcond(), js.rcond_bound());
        println!(
            "elbows ±{elbow} rad: 1/κ₁ {exact:.3e}, bound {bound:.3e} ({:.1} × below)",
            exact / bound
        );
        assert!(
            bound <= exact && bound >= BOUND_MARGIN * 2e-3,
            "{bound:e} {exact:e}"
        );
    }
}

/// The solve's kernels for the ARL robot's capacity (N = 8: loops unrolled to constant bounds,
/// the size a mask) give the bits of the run-time loops, which a capacity of 12 runs: the
/// same J^S and targets in both, every decision, u̇, 1/κ₁ figure and error equal. The
/// matrices are the robot's J^S free and holding an object, dense random ones of every size up
/// to 8 with rows scaled over 16 decades, and ones made singular, with a zero row, or with an
/// entry ∞ or NaN.
#[test]
fn the_fixed_kernels_give_the_bits_of_the_run_time_ones() {
    use dynamics::SMatrix;
    use dynamics::arl::ARL_CAPACITY;
    type Wide = AugmentedJacobian<12>;
    fn widen(
        js: &AugmentedJacobian<ARL_CAPACITY>,
        t: &SVector<f64, ARL_CAPACITY>,
    ) -> (Wide, SVector<f64, 12>) {
        let (mut j, mut b, mut tw) = (
            SMatrix::<f64, 12, 12>::zeros(),
            SVector::<f64, 12>::zeros(),
            SVector::<f64, 12>::zeros(),
        );
        for r in 0..ARL_CAPACITY {
            b[r] = js.bias[r];
            tw[r] = t[r];
            for c in 0..ARL_CAPACITY {
                j[(r, c)] = js.j[(r, c)];
            }
        }
        (Wide::from_parts(j, b, js.rows(), js.cols()).unwrap(), tw)
    }
    fn bits<const M: usize>(x: &SVector<f64, M>) -> Vec<u64> {
        x.iter().map(|v| v.to_bits()).collect()
    }
    fn err_bits(e: &dynamics::SolveError) -> String {
        match e {
            dynamics::SolveError::Singular { rcond } => format!("Singular {:x}", rcond.to_bits()),
            other => format!("{other:?}"),
        }
    }
    let robots = free_and_holding();
    let mut draw = splitmix(0x0008_2026);
    let (mut solved, mut refused) = (0, 0);
    for case in 0..6000 {
        let mut t = SVector::<f64, ARL_CAPACITY>::zeros();
        for v in t.iter_mut() {
            *v = 2.0 * draw() - 1.0;
        }
        let js = if case % 3 < 2 {
            let robot = &robots[case % 2];
            let m = &robot.model;
            let (mut q, mut u) = (
                SVector::<f64, ARL_CAPACITY>::zeros(),
                SVector::<f64, ARL_CAPACITY>::zeros(),
            );
            for i in 0..m.dofs() {
                q[i] = 4.0 * draw() - 2.0;
                u[i] = 2.0 * draw() - 1.0;
            }
            let bend = 10f64.powf(-8.0 * draw());
            q[4] = bend;
            q[6] = -bend * draw();
            let k = Kinematics::new(m, &q, &u);
            AugmentedJacobian::assemble(m, &k, robot.objectives().as_slice()).unwrap()
        } else {
            let n = 1 + (draw() * 8.0) as usize % 8;
            let mut j = SMatrix::<f64, ARL_CAPACITY, ARL_CAPACITY>::zeros();
            for r in 0..n {
                let row_scale = 10f64.powf(16.0 * draw() - 8.0);
                for c in 0..n {
                    // A sparse matrix now and then, as J^S is: zeros skip row operations.
                    j[(r, c)] = if draw() < 0.2 {
                        0.0
                    } else {
                        row_scale * (2.0 * draw() - 1.0)
                    };
                }
            }
            match (case / 3) % 8 {
                0 if n > 1 => {
                    let src = j.row(0).into_owned();
                    j.set_row(n - 1, &src);
                }
                1 => j.row_mut(n - 1).fill(0.0),
                2 => j[(n - 1, 0)] = f64::INFINITY,
                3 => j[(0, n - 1)] = f64::NAN,
                _ => {}
            }
            AugmentedJacobian::from_parts(j, SVector::zeros(), n, n).unwrap()
        };
        let (wide, tw) = widen(&js, &t);
        let n = js.cols();
        assert_eq!(
            js.rcond().to_bits(),
            wide.rcond().to_bits(),
            "case {case}: 1/κ₁"
        );
        assert_eq!(
            js.rcond_bound().to_bits(),
            wide.rcond_bound().to_bits(),
            "case {case}: bound"
        );
        for limit in [1e-9, 2e-3, js.rcond()] {
            match (
                js.solve_with_conditioning(&t, limit),
                wide.solve_with_conditioning(&tw, limit),
            ) {
                (Ok((x, cx)), Ok((y, cy))) => {
                    assert_eq!(bits(&x), bits(&y)[..ARL_CAPACITY], "case {case}: u̇");
                    assert!(y.iter().skip(n).all(|v| *v == 0.0));
                    assert_eq!(
                        (cx.rcond.to_bits(), cx.exact),
                        (cy.rcond.to_bits(), cy.exact),
                        "case {case}"
                    );
                    solved += 1;
                }
                (Err(a), Err(b)) => {
                    assert_eq!(err_bits(&a), err_bits(&b), "case {case}");
                    refused += 1;
                }
                (a, b) => panic!("case {case}: {a:?} against {b:?}"),
            }
            match (
                js.solve_with_rcond(&t, limit),
                wide.solve_with_rcond(&tw, limit),
            ) {
                (Ok((x, rx)), Ok((y, ry))) => {
                    assert_eq!(bits(&x), bits(&y)[..ARL_CAPACITY], "case {case}: u̇ exact");
                    assert_eq!(rx.to_bits(), ry.to_bits(), "case {case}");
                }
                (Err(a), Err(b)) => assert_eq!(err_bits(&a), err_bits(&b), "case {case}"),
                (a, b) => panic!("case {case}: {a:?} against {b:?}"),
            }
        }
    }
    println!(
        "fixed against run-time kernels: {solved} solves equal to the bit, {refused} refusals equal"
    );
    assert!(
        solved > 10_000 && refused > 500,
        "{solved} solved, {refused} refused"
    );
}

/// A NaN or ∞ anywhere in J^S is refused as `NonFinite` by every solve, at the ARL capacity
/// (the fixed kernels) and at a wider one (the loops to n): a non-finite entry in one column
/// must not be lost to a later column's finite sum.
#[test]
fn a_non_finite_entry_anywhere_in_js_is_refused() {
    use dynamics::arl::ARL_CAPACITY;
    use dynamics::{SMatrix, SolveError};
    fn check<const N: usize>(js: &AugmentedJacobian<ARL_CAPACITY>, at: (usize, usize), bad: f64) {
        let (mut j, mut b) = (SMatrix::<f64, N, N>::zeros(), SVector::<f64, N>::zeros());
        for r in 0..js.rows() {
            b[r] = js.bias[r];
            for c in 0..js.cols() {
                j[(r, c)] = js.j[(r, c)];
            }
        }
        j[at] = bad;
        let js = AugmentedJacobian::from_parts(j, b, js.rows(), js.cols()).unwrap();
        let t = SVector::<f64, N>::zeros();
        let case = format!("capacity {N}, {bad} at {at:?}");
        assert_eq!(js.solve(&t), Err(SolveError::NonFinite), "solve, {case}");
        assert_eq!(
            js.solve_with_rcond(&t, 1e-12),
            Err(SolveError::NonFinite),
            "solve_with_rcond, {case}"
        );
        assert_eq!(
            js.solve_damped(&t, 1e-2),
            Err(SolveError::NonFinite),
            "solve_damped, {case}"
        );
        assert_eq!(js.rcond(), 0.0, "rcond, {case}");
        assert_eq!(js.rcond_bound(), 0.0, "rcond_bound, {case}");
    }
    for robot in free_and_holding() {
        let m = &robot.model;
        let q = SVector::<f64, ARL_CAPACITY>::from_fn(|i, _| 0.3 + 0.1 * i as f64);
        let k = Kinematics::new(m, &q, &SVector::zeros());
        let js = AugmentedJacobian::assemble(m, &k, robot.objectives().as_slice()).unwrap();
        for r in 0..js.rows() {
            for c in 0..js.cols() {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    check::<ARL_CAPACITY>(&js, (r, c), bad);
                    check::<12>(&js, (r, c), bad);
                }
            }
        }
    }
}

/// `assemble_in` on storage that held other rows gives `assemble`'s J^S and b^S to the bit, with
/// nothing left of what was there; an objective it cannot build leaves it with no rows.
#[test]
fn assembly_in_place_replaces_the_rows_it_held() {
    let robots = free_and_holding();
    let mut draw = splitmix(0x0026_1225);
    let mut js = AugmentedJacobian::empty();
    assert_eq!((js.rows(), js.cols()), (0, 0));
    for case in 0..200 {
        let robot = &robots[case % 2];
        let m = &robot.model;
        let (mut q, mut u) = (
            SVector::<f64, { dynamics::arl::ARL_CAPACITY }>::zeros(),
            SVector::<f64, { dynamics::arl::ARL_CAPACITY }>::zeros(),
        );
        for i in 0..m.dofs() {
            q[i] = 4.0 * draw() - 2.0;
            u[i] = 2.0 * draw() - 1.0;
        }
        let k = Kinematics::new(m, &q, &u);
        let all = robot.objectives();
        // Fewer rows than the last case now and then: the rows past them must be cleared.
        let objectives = &all.as_slice()[..all.as_slice().len() - case % 3];
        js.assemble_in(m, &k, objectives).unwrap();
        let fresh = AugmentedJacobian::assemble(m, &k, objectives).unwrap();
        assert_eq!((js.rows(), js.cols()), (fresh.rows(), fresh.cols()));
        let bits = |a: &AugmentedJacobian<{ dynamics::arl::ARL_CAPACITY }>| {
            (a.j.iter().chain(a.bias.iter()))
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&js), bits(&fresh), "case {case}");
    }
    let k = Kinematics::new(&robots[0].model, &SVector::zeros(), &SVector::zeros());
    let missing = dynamics::model::PointId(99);
    assert_eq!(
        js.assemble_in(
            &robots[0].model,
            &k,
            &[
                Objective::LinearMomentumRate,
                Objective::PointAcceleration(missing)
            ]
        ),
        Err(dynamics::rows::RowError::NoSuchPoint(missing))
    );
    assert_eq!((js.rows(), js.cols()), (0, 0));
}

/// Damped least squares on a J^S with fewer rows than speeds (the tips and L̇ of the free robot:
/// 6 × 7) against the formula in nalgebra's own matrices: u̇ = J̃ᵀ (J̃ J̃ᵀ + μ² I)⁻¹ D (a − b),
/// with D the rows' reciprocal max-norms and J̃ = D J.
#[test]
fn damped_least_squares_with_fewer_rows_than_speeds_meets_its_formula() {
    use dynamics::SMatrix;
    let robot = arl();
    let m = &robot.model;
    let objectives = [
        Objective::PointAcceleration(robot.tips[0]),
        Objective::PointAcceleration(robot.tips[1]),
        Objective::LinearMomentumRate,
    ];
    let mut draw = splitmix(0x0026_d1e5);
    let mu = 0.05;
    for case in 0..100 {
        let (mut q, mut u, mut t) = (
            SVector::<f64, { dynamics::arl::ARL_CAPACITY }>::zeros(),
            SVector::<f64, { dynamics::arl::ARL_CAPACITY }>::zeros(),
            SVector::<f64, { dynamics::arl::ARL_CAPACITY }>::zeros(),
        );
        for i in 0..m.dofs() {
            q[i] = 4.0 * draw() - 2.0;
            u[i] = 2.0 * draw() - 1.0;
        }
        for v in t.iter_mut().take(6) {
            *v = 2.0 * draw() - 1.0;
        }
        let k = Kinematics::new(m, &q, &u);
        let js = AugmentedJacobian::assemble(m, &k, &objectives).unwrap();
        assert_eq!((js.rows(), js.cols()), (6, 7));
        let x = js.solve_damped(&t, mu).unwrap();
        let (mut jt, mut rhs) = (SMatrix::<f64, 6, 7>::zeros(), SVector::<f64, 6>::zeros());
        for r in 0..6 {
            let s = (0..7).map(|c| js.j[(r, c)].abs()).fold(0.0, f64::max);
            for c in 0..7 {
                jt[(r, c)] = js.j[(r, c)] / s;
            }
            rhs[r] = (t[r] - js.bias[r]) / s;
        }
        let g = jt * jt.transpose() + SMatrix::<f64, 6, 6>::identity() * (mu * mu);
        let reference = jt.transpose() * g.cholesky().unwrap().solve(&rhs);
        let scale = reference.amax().max(1.0);
        for c in 0..7 {
            assert!(
                (x[c] - reference[c]).abs() <= 1e-12 * scale,
                "case {case}, speed {c}: {} against {}",
                x[c],
                reference[c]
            );
        }
        assert_eq!(x[7], 0.0, "case {case}: past the speeds");
    }
}
