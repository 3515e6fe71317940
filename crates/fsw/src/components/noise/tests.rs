use super::*;

/// A deterministic Gaussian sequence (xorshift and Box–Muller).
fn gaussian(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    let mut uniform = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    move || {
        let (u, v) = (uniform(), uniform());
        libm::sqrt(-2.0 * libm::log(u)) * libm::cos(2.0 * core::f64::consts::PI * v)
    }
}

/// An α-β filter on a constant-velocity target with the monitor's gains, fed `sigma` noise:
/// returns the monitor after `seconds` and the filter's RMS position error over the last
/// half.
fn fly(sigma: f64, adapt: bool, seconds: f64) -> (NoiseMonitor, f64) {
    let (a0, b0, t) = (0.15, 0.02, 1.0 / 30.0);
    let mut m = NoiseMonitor::new(0.001, a0);
    let mut n = gaussian(0x9e37_79b9_7f4a_7c15);
    let (mut x, mut v) = (0.0, 0.0);
    let (mut sq, mut count) = (0.0, 0.0);
    let steps = (seconds / t) as u32;
    for k in 0..steps {
        let time = f64::from(k) * t;
        let truth = 0.3 + 0.01 * time;
        x += v * t;
        let e = truth + sigma * n() - x;
        m.update(&[e], t);
        let (a, b) = if adapt { m.scale(a0, b0) } else { (a0, b0) };
        x += a * e;
        v += b * e / t;
        if k > steps / 2 {
            sq += (x - truth) * (x - truth);
            count += 1.0;
        }
    }
    (m, libm::sqrt(sq / count))
}

#[test]
fn the_design_noise_leaves_the_gains_as_designed() {
    let (m, _) = fly(0.001, true, 60.0);
    // The design noise reads as itself to within the averaging's scatter (5 s of 30 Hz:
    // 150 samples, a 1/√75 ≈ 12 % scatter of the mean square, 6 % of its root).
    assert!(m.ratio() < 1.2, "{}", m.ratio());
    // A quieter camera does not raise the gains.
    let (m, _) = fly(0.0002, true, 60.0);
    assert_eq!(m.ratio(), 1.0);
    assert_eq!(m.scale(0.15, 0.02), (0.15, 0.02));
}

#[test]
fn twice_the_noise_reads_as_twice_and_the_gains_follow() {
    let (m, _) = fly(0.002, true, 60.0);
    let k = m.ratio();
    assert!((1.7..2.3).contains(&k), "{k}");
    let (a, b) = m.scale(0.15, 0.02);
    assert!((a - 0.15 / libm::sqrt(k)).abs() < 1e-12 && (b - 0.02 / k).abs() < 1e-12);
}

/// The point of it: with twice the design noise, the adapted filter's error is below the
/// fixed one's (for white noise on a constant velocity the α-β error variance goes as
/// α/2 + β/(2α) for small gains: about 0.84 of the fixed filter's RMS at k = 2).
#[test]
fn adapted_gains_filter_a_noisier_camera_better() {
    let (_, fixed) = fly(0.002, false, 120.0);
    let (_, adapted) = fly(0.002, true, 120.0);
    assert!(adapted < 0.93 * fixed, "{adapted} vs {fixed}");
}

#[test]
fn a_wild_sighting_moves_the_estimate_little_and_nonsense_is_ignored() {
    let mut m = NoiseMonitor::new(0.001, 0.15);
    m.update(&[1.0, -1.0], 1.0 / 30.0);
    // Clipped at 4σ: the mean square rises by at most (16 − 1)/150 of the design's.
    assert!(
        m.ratio() < libm::sqrt(1.0 + 15.0 / 150.0) + 1e-12,
        "{}",
        m.ratio()
    );
    let before = m;
    m.update(&[f64::NAN, 0.0], 1.0 / 30.0);
    m.update(&[0.01], 0.0);
    m.update(&[0.01], f64::NAN);
    m.update(&[], 1.0 / 30.0);
    assert_eq!(m, before);
    // A long run of huge innovations, either way, saturates at the largest ratio.
    for k in 0..10_000 {
        m.update(&[if k % 2 == 0 { 1.0 } else { -1.0 }], 1.0 / 30.0);
    }
    assert_eq!(m.ratio(), CLIP.min(MAX_RATIO));
}
