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
            made += Wrench::new(dx, dy, j.position[0] * dy - j.position[1] * dx) * (j.thrust * u);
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

/// The pruned search chooses what the exhaustive one chooses, pattern and cost bit for bit, over
/// random demands (in reach and far out of it), masks, gas shifts, weights and derated jets.
#[test]
fn pruned_search_equals_exhaustive_bit_for_bit() {
    let mut rng = Rng(0xA110C);
    let weights = [
        AllocWeights::DEFAULT,
        AllocWeights {
            force: 3.0,
            torque: 100.0,
            gas: 0.5,
        },
        AllocWeights {
            force: 1.0,
            torque: 32.0,
            gas: 1e-6,
        },
        AllocWeights {
            force: 1.0,
            torque: 1.0,
            gas: 0.0,
        },
    ];
    let mut pruned_runs = 0;
    for (k, q) in weights.into_iter().enumerate() {
        let mut g = geom();
        if k == 1 {
            g = g.derated(3, 0.4).unwrap();
        }
        let table = PatternTable::new(&g, q);
        for i in 0..40_000 {
            let reach = [0.05, 0.5, 2.5, 40.0][i % 4];
            let d = Wrench::new(rng.sym(reach), rng.sym(reach), rng.sym(reach * 0.3));
            let base = if i % 3 == 0 {
                0
            } else {
                (rng.next_u64() & 0xFF) as u8
            };
            let free = if i % 5 == 0 {
                0xFF
            } else {
                (rng.next_u64() & 0xFF) as u8
            };
            // What the committed search passes: g (h/h' − 1) for minimum pulses h of 1–20 slots
            // and close-minus-open delays δ of −2 to 2.
            let h = 1.0 + (rng.next_u64() % 20) as f64;
            let delta = (rng.next_u64() % 5) as f64 - 2.0;
            let gas_adjust = if i % 2 == 0 {
                0.0
            } else {
                q.gas * (h / (h + delta).max(1.0) - 1.0)
            };
            let fast = table.best_in(d, base, free, gas_adjust);
            let slow = table.best_exhaustive(d, base, free, gas_adjust);
            assert_eq!(
                fast.pattern, slow.pattern,
                "{q:?} {d:?} {base:#x} {free:#x}"
            );
            assert_eq!(fast.cost.to_bits(), slow.cost.to_bits(), "{q:?} {d:?}");
            pruned_runs += usize::from(table.cost_scale.is_some());
        }
    }
    // Three of the four weightings have a gas cost, and are searched pruned.
    assert_eq!(pruned_runs, 3 * 40_000);
}

/// Demands the bound cannot serve (not finite, huge) still get the exhaustive search's choice.
#[test]
fn pruned_search_falls_back_where_the_bound_fails() {
    let table = PatternTable::new(&geom(), AllocWeights::DEFAULT);
    for d in [
        Wrench::new(f64::NAN, 0.0, 0.0),
        Wrench::new(f64::INFINITY, -1.0, 0.0),
        Wrench::new(1e200, 1e200, 1e150),
        Wrench::new(-1e60, 3.0, 0.0),
    ] {
        let fast = table.best_in(d, 0, 0xFF, 0.0);
        let slow = table.best_exhaustive(d, 0, 0xFF, 0.0);
        assert_eq!(fast.pattern, slow.pattern, "{d:?}");
        assert_eq!(fast.cost.to_bits(), slow.cost.to_bits(), "{d:?}");
    }
}

/// The pattern orders of the pruned search: every pattern once, by open valves then number.
#[test]
fn patterns_by_valves_cover_each_pattern_once_in_order() {
    let mut seen = [false; PATTERN_COUNT];
    for w in BY_VALVES.windows(2) {
        let (a, b) = (w[0], w[1]);
        assert!(
            (a.count_ones(), a) < (b.count_ones(), b),
            "{a:#x} before {b:#x}"
        );
    }
    for &p in &BY_VALVES {
        seen[usize::from(p)] = true;
    }
    assert!(seen.iter().all(|s| *s));
    for n in 0..=THRUSTER_COUNT {
        for &p in &BY_VALVES[VALVES_START[n]..VALVES_START[n + 1]] {
            assert_eq!(p.count_ones() as usize, n);
        }
    }
    assert_eq!(VALVES_START[THRUSTER_COUNT + 1], PATTERN_COUNT);
}
