#!/bin/sh
# The bench's planar computed-torque step (`arl7/computed_torque_step`, the same seeded inputs)
# of this tree against the one issue 26 quotes at 623 ns: commit 49165b1 (2026-12-15).
#
#   sh crates/dynamics/benches/against_49165b1.sh [rounds]
#   BASE=<commit> sh crates/dynamics/benches/against_49165b1.sh [rounds]
#
# `BASE` times this tree against another commit instead (one whose `dynamics` has the same
# `ArlRobot`, `Kinematics`, `AugmentedJacobian::assemble` and `inverse_dynamics`): a change
# against its parent, say.
#
# Both builds of `dynamics` are linked into one program (the old one renamed by its version)
# and timed in alternating batches of 2 000 steps, so that the machine's changes of speed, large
# from one minute to the next on a shared VM, fall on both alike. It prints the ratio of the
# least batch means and the median of the rounds' ratios, and fails if the two steps do not
# give the same τ to the bit. It needs git and cargo; it builds in a temporary directory, which
# it removes with the worktree it adds.
set -eu
rounds=${1:-400}
base=${BASE:-49165b1}
root=$(git rev-parse --show-toplevel)
work=$(mktemp -d)
cleanup() {
    git -C "$root" worktree remove --force "$work/base" >/dev/null 2>&1 || true
    rm -rf "$work"
}
trap cleanup EXIT INT TERM
git -C "$root" worktree add -q --detach "$work/base" "$base"
# Two packages of one name and version cannot share a lock file: the old one is 0.0.1 here.
sed -i 's/^version.workspace = true/version = "0.0.1"/' "$work/base/crates/dynamics/Cargo.toml"
mkdir -p "$work/pair/src"
cat > "$work/pair/Cargo.toml" <<TOML
[package]
name = "step-pair"
version = "0.0.0"
edition = "2024"
publish = false

[dependencies]
base = { package = "dynamics", path = "$work/base/crates/dynamics" }
here = { package = "dynamics", path = "$root/crates/dynamics" }

# The workspace's bench profile.
[profile.release]
lto = "fat"
codegen-units = 1
debug = "line-tables-only"

[workspace]
TOML
cat > "$work/pair/src/main.rs" <<'RS'
//! The planar computed-torque step of two builds of `dynamics` in one process, timed in
//! alternating batches so that the machine's changes of speed fall on both alike.
use std::hint::black_box;
use std::time::Instant;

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
    fn vec(&mut self, n: usize, scale: f64) -> [f64; 8] {
        let mut v = [0.0; 8];
        for x in v.iter_mut().take(n) {
            *x = scale * (2.0 * self.unit() - 1.0);
        }
        v
    }
}

// `here` builds J^S in place (`assemble_in`, as the flight's step does); the base with
// `assemble`, which every commit has.
macro_rules! rows_of {
    (base, $m:expr, $k:expr, $o:expr) => {
        base::AugmentedJacobian::assemble($m, $k, $o).unwrap()
    };
    (here, $m:expr, $k:expr, $o:expr) => {{
        let mut js = here::AugmentedJacobian::empty();
        js.assemble_in($m, $k, $o).unwrap();
        js
    }};
}

macro_rules! step_of {
    ($krate:ident) => {{
        let robot = $krate::ArlRobot::new(
            &$krate::ArlParams::representative(),
            $krate::BaseJoint::Free,
        )
        .unwrap();
        let mut rng = Seeded(7);
        let n = robot.model.dofs();
        let mut q = rng.vec(n, 1.0);
        q[4] = 1.1;
        q[6] = -1.1;
        let q = $krate::SVector::<f64, 8>::from(q);
        let u = $krate::SVector::<f64, 8>::from(rng.vec(n, 0.5));
        let _udot = rng.vec(n, 1.0);
        let targets = $krate::SVector::<f64, 8>::from(rng.vec(4, 0.2));
        let objectives = robot.objectives();
        move || -> [f64; 8] {
            let m = &robot.model;
            let k = $krate::Kinematics::new(m, black_box(&q), black_box(&u));
            let js = rows_of!($krate, m, &k, objectives.as_slice());
            let ud = js.solve(black_box(&targets)).unwrap();
            let tau = $krate::inverse_dynamics(m, &k, &ud, &[]).tau;
            let mut out = [0.0; 8];
            out.copy_from_slice(tau.as_slice());
            out
        }
    }};
}

fn batch(f: &mut dyn FnMut() -> [f64; 8], calls: u32) -> f64 {
    let start = Instant::now();
    for _ in 0..calls {
        black_box(f());
    }
    start.elapsed().as_secs_f64() * 1e9 / f64::from(calls)
}

fn main() {
    let rounds: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(400);
    let name = std::env::args().nth(2).unwrap_or_else(|| "base".into());
    let mut base = step_of!(base);
    let mut here = step_of!(here);
    let bits = |t: [f64; 8]| t.map(f64::to_bits);
    if bits(base()) != bits(here()) {
        eprintln!("the two steps give different τ: {:?} against {:?}", base(), here());
        std::process::exit(1);
    }
    let (mut best_base, mut best_here) = (f64::INFINITY, f64::INFINITY);
    let mut ratios = Vec::with_capacity(rounds);
    for r in 0..rounds {
        let (b, h) = if r % 2 == 0 {
            let b = batch(&mut base, 2000);
            (b, batch(&mut here, 2000))
        } else {
            let h = batch(&mut here, 2000);
            (batch(&mut base, 2000), h)
        };
        best_base = best_base.min(b);
        best_here = best_here.min(h);
        ratios.push(h / b);
    }
    ratios.sort_by(f64::total_cmp);
    let q = |p: f64| ratios[((ratios.len() - 1) as f64 * p).round() as usize];
    println!("the same τ to the bit; {rounds} rounds of 2 000 calls of each, in turns");
    println!("least batch mean: {name} {best_base:.1} ns, this tree {best_here:.1} ns, ratio {:.3}", best_here / best_base);
    println!("ratio of the rounds: median {:.3}, quartiles {:.3} to {:.3}", q(0.5), q(0.25), q(0.75));
}
RS
echo "building $base and this tree into one program (release, fat LTO)"
(cd "$work/pair" && CARGO_TARGET_DIR="$work/target" cargo build -q --release)
"$work/target/release/step-pair" "$rounds" "$base"
