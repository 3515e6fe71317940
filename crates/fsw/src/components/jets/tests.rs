use super::*;

const DT: f64 = 0.004;

/// Flies `seconds` of duty patterns (each jet's duty a slow sine of its own period, and
/// jets 0 and 7, parallel on opposite edges, always together), the residual being what
/// jet `weak` at `eta` would leave, averaged over 1 s, plus a constant and a ±0.05 N
/// wobble; returns the fit.
fn fly(weak: Option<(usize, f64)>, seconds: f64, heading: f64) -> JetHealth {
    fly_at(weak, seconds, heading, DT)
}

/// [`fly`] at a cycle of `dt`.
fn fly_at(weak: Option<(usize, f64)>, seconds: f64, heading: f64, dt: f64) -> JetHealth {
    let g = ThrusterGeometry::square_pairs(0.25, 1.0).unwrap();
    let mut h = JetHealth::new(&g);
    let mut r = [0.0; 3];
    let (s, c) = (libm::sin(heading), libm::cos(heading));
    let steps = (seconds / dt) as usize;
    for k in 0..steps {
        let t = k as f64 * dt;
        let mut flow = [0.0; THRUSTER_COUNT];
        for (i, f) in flow.iter_mut().enumerate() {
            let period = 3.0 + i as f64;
            *f = 0.5 + 0.5 * libm::sin(2.0 * core::f64::consts::PI * t / period);
        }
        flow[7] = flow[0];
        let mut missing = [0.0; 3];
        if let Some((i, eta)) = weak {
            let b = g.thrusters()[i];
            let [dx, dy] = b.direction;
            let f = [(c * dx - s * dy) * b.thrust, (s * dx + c * dy) * b.thrust];
            let tz = (b.position[0] * dy - b.position[1] * dx) * b.thrust;
            missing = [
                (eta - 1.0) * f[0] * flow[i],
                (eta - 1.0) * f[1] * flow[i],
                (eta - 1.0) * tz * flow[i],
            ];
        }
        let wobble = 0.05 * libm::sin(2.0 * core::f64::consts::PI * t / 0.7);
        for k in 0..3 {
            r[k] += dt / REGRESSOR_TIME * (missing[k] - r[k]);
        }
        let y = [r[0] + 0.05 + wobble, r[1] - 0.03 - wobble, r[2] + 0.01];
        h.step(&g, &flow, heading, y, dt);
    }
    h
}

#[test]
fn a_weak_jet_is_named_with_its_efficiency() {
    for (jet, eta, heading) in [(3, 0.5, 0.3), (0, 0.6, -1.2), (7, 0.4, 2.5), (5, 0.7, 0.0)] {
        let s = fly(Some((jet, eta)), 12.0, heading)
            .suspect()
            .unwrap_or_else(|| panic!("jet {jet} at {eta}: no suspect"));
        assert_eq!(usize::from(s.thruster), jet, "{s:?}");
        assert!(
            (s.efficiency - eta).abs() < 0.05,
            "jet {jet} at {eta}: {s:?}"
        );
        assert!(s.explained > 0.7, "{s:?}");
    }
}

#[test]
fn healthy_jets_leave_nobody_suspect() {
    assert_eq!(fly(None, 12.0, 0.3).suspect(), None);
}

/// Nothing is judged in the first two seconds, nor after a derating until two more have
/// passed; the derated jet's average is scaled with its column, so it is not suspected again.
#[test]
#[allow(clippy::needless_range_loop)] // three components, indexed alike
fn nothing_is_judged_before_the_window_settles() {
    assert_eq!(fly(Some((3, 0.5)), SETTLE_TIME - 0.01, 0.3).suspect(), None);
    let mut h = fly(Some((3, 0.5)), 12.0, 0.3);
    let before = h.regressor(3);
    h.derated(3, 0.5);
    assert_eq!(h.suspect(), None);
    for k in 0..3 {
        assert!((h.regressor(3)[k] - 0.5 * before[k]).abs() < 1e-12);
    }
}

/// A non-finite residual or heading leaves the sums alone.
#[test]
fn non_finite_inputs_are_ignored() {
    let g = ThrusterGeometry::square_pairs(0.25, 1.0).unwrap();
    let mut h = fly(Some((2, 0.5)), 12.0, 0.3);
    let want = h.suspect();
    h.step(&g, &[1.0; THRUSTER_COUNT], f64::NAN, [0.0; 3], DT);
    h.step(
        &g,
        &[1.0; THRUSTER_COUNT],
        0.0,
        [f64::INFINITY, 0.0, 0.0],
        DT,
    );
    assert_eq!(h.suspect(), want);
    assert!(want.is_some());
}

/// The averaged contribution written out from the layout at heading 0: a cycle as long as
/// the averaging time takes it whole, a quarter of one takes a quarter of it (from zero); an
/// index past the last jet reads the last jet's.
#[test]
fn the_regressor_is_each_jets_counted_contribution() {
    let g = ThrusterGeometry::square_pairs(0.25, 1.0).unwrap();
    // The moment arm: the mean of |r × d| over the jets (all push with 1 N here).
    let arm = g
        .thrusters()
        .iter()
        .map(|t| libm::fabs(t.position[0] * t.direction[1] - t.position[1] * t.direction[0]))
        .sum::<f64>()
        / THRUSTER_COUNT as f64;
    let flow: [f64; THRUSTER_COUNT] = core::array::from_fn(|i| 0.1 * (i + 1) as f64);
    let want = |i: usize, share: f64| {
        let t = g.thrusters()[i];
        let tz = t.position[0] * t.direction[1] - t.position[1] * t.direction[0];
        [
            share * flow[i] * t.direction[0] * t.thrust,
            share * flow[i] * t.direction[1] * t.thrust,
            share * flow[i] * tz * t.thrust / arm,
        ]
    };
    for (dt, share) in [(REGRESSOR_TIME, 1.0), (0.25 * REGRESSOR_TIME, 0.25)] {
        let mut h = JetHealth::new(&g);
        h.step(&g, &flow, 0.0, [0.0; 3], dt);
        for i in 0..THRUSTER_COUNT {
            let (got, w) = (h.regressor(i), want(i, share));
            for k in 0..3 {
                assert!(
                    (got[k] - w[k]).abs() < 1e-12,
                    "jet {i} dt {dt}: {got:?} {w:?}"
                );
            }
            assert!(libm::hypot(got[0], got[1]) > 0.0);
        }
        assert_eq!(h.regressor(THRUSTER_COUNT), h.regressor(THRUSTER_COUNT - 1));
        assert_eq!(h.regressor(200), h.regressor(THRUSTER_COUNT - 1));
    }
}

/// The window fades: after n cycles of dt its weight is the geometric sum
/// Σ (1 − dt/4 s)^k = (1 − f^n) / (1 − f), below 4 s / dt however long it runs.
#[test]
fn the_window_weight_is_a_geometric_sum() {
    let g = ThrusterGeometry::square_pairs(0.25, 1.0).unwrap();
    let mut h = JetHealth::new(&g);
    let f: f64 = 0.999; // 1 − 0.004 / 4
    for n in 1..=3000 {
        h.step(&g, &[0.5; THRUSTER_COUNT], 0.3, [0.1, -0.2, 0.05], DT);
        if n % 500 == 0 {
            let want = (1.0 - f.powi(n)) / (1.0 - f);
            assert!((h.w - want).abs() < 1e-6 * want, "{n}: {} {want}", h.w);
            assert!(h.w < 1000.0);
        }
    }
    assert!((h.age - 3000.0 * DT).abs() < 1e-9);
}

/// A cycle of no length (or negative) is no sample: the fit stays exactly as it was.
#[test]
fn a_cycle_of_no_length_is_ignored() {
    let g = ThrusterGeometry::square_pairs(0.25, 1.0).unwrap();
    let mut h = fly(Some((2, 0.5)), 12.0, 0.3);
    let (want, w, age) = (h.suspect(), h.w, h.age);
    assert!(want.is_some());
    for dt in [0.0, -DT] {
        h.step(&g, &[1.0; THRUSTER_COUNT], 0.3, [5.0, -3.0, 1.0], dt);
    }
    assert_eq!((h.suspect(), h.w, h.age), (want, w, age));
}

/// Judging starts two seconds after a start: just past them a weak jet is already named
/// (and before them nothing, `nothing_is_judged_before_the_window_settles`).
#[test]
fn judging_starts_at_two_seconds() {
    assert_eq!(SETTLE_TIME, 2.0);
    let s = fly(Some((3, 0.5)), 2.0 + 0.3, 0.3).suspect();
    assert_eq!(s.map(|s| s.thruster), Some(3), "{s:?}");
}

/// At exactly two seconds (512 cycles of 1/256 s, a sum with no rounding) judging has begun.
#[test]
fn judging_starts_at_exactly_two_seconds() {
    let h = fly_at(Some((3, 0.5)), 2.0, 0.3, 1.0 / 256.0);
    assert_eq!(h.age, 2.0);
    let s = h.suspect();
    assert_eq!(s.map(|s| s.thruster), Some(3), "{s:?}");
}

/// Sums written by hand: weight `w`, the residual's mean zero and its variation `var_y`,
/// and for the jets listed a mean-zero contribution of variation `var_i` and covariance
/// `cov` with the residual; every other jet never varied.
fn sums(w: f64, var_y: f64, jets: &[(usize, f64, f64)]) -> JetHealth {
    let g = ThrusterGeometry::square_pairs(0.25, 1.0).unwrap();
    let mut h = JetHealth::new(&g);
    h.age = 10.0;
    h.w = w;
    h.syy = var_y;
    for &(i, var_i, cov) in jets {
        h.sii[i] = var_i;
        h.siy[i] = cov;
    }
    h
}

/// The suspect's figures from the sums: explained = cov² / (var_i var_y), efficiency
/// 1 + cov / var_i; here 0.0009 / (0.04 · 0.03) = 0.75 and 1 − 0.75 = 0.25.
#[test]
fn the_suspects_figures_from_hand_written_sums() {
    let s = sums(4.0, 0.03, &[(2, 0.04, -0.03)]).suspect().unwrap();
    assert_eq!(s.thruster, 2);
    assert!((s.explained - 0.75).abs() < 1e-12, "{s:?}");
    assert!((s.efficiency - 0.25).abs() < 1e-12, "{s:?}");
}

/// A jet is judged from the least excitation on: its variation at exactly
/// MIN_EXCITATION² · w is judged, a hair below it is not.
#[test]
fn excitation_sampled_at_its_threshold() {
    let w = 4.0;
    let at = MIN_EXCITATION * MIN_EXCITATION * w;
    // Explaining all of the residual's variation: var_y = cov² / var_i.
    let (cov, below) = (0.5 * at, at * (1.0 - 1e-9));
    let s = sums(w, cov * cov / at, &[(5, at, cov)]).suspect();
    assert_eq!(s.map(|s| s.thruster), Some(5), "{s:?}");
    assert_eq!(
        sums(w, cov * cov / below, &[(5, below, cov)]).suspect(),
        None
    );
}

/// The jet explaining most is the suspect, wherever it sits; of two explaining the same,
/// the first.
#[test]
fn the_suspect_is_the_jet_explaining_most() {
    // explained: 0.75, 0.9 and 0.8 (cov² = explained · var_i · var_y, var_y = 1).
    let jets = [
        (0, 1.0, libm::sqrt(0.75)),
        (1, 1.0, libm::sqrt(0.9)),
        (2, 1.0, libm::sqrt(0.8)),
    ];
    let s = sums(4.0, 1.0, &jets).suspect().unwrap();
    assert_eq!(s.thruster, 1, "{s:?}");
    assert!((s.explained - 0.9).abs() < 1e-12);
    let s = sums(4.0, 1.0, &[(4, 1.0, 0.9), (6, 1.0, 0.9)])
        .suspect()
        .unwrap();
    assert_eq!(s.thruster, 4, "{s:?}");
    // Below the least share explained, nobody.
    assert_eq!(
        sums(4.0, 1.0, &[(3, 1.0, libm::sqrt(0.59))]).suspect(),
        None
    );
}
