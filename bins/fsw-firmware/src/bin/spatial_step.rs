//! The spatial computed-torque step of the 20-DoF dual-arm free flyer (`dynamics::spatial`) on
//! the Cortex-M7: kinematics, the 20 rows (both tool frames, L̇, Ḣ, the two upper-arm rolls),
//! the LU solve with its conditioning check, and the O(n) recursion, counted in instructions
//! the way the fast tick is (SysTick under QEMU's `-icount shift=0`).
//!
//! `cargo run --release --bin spatial_step` in this directory (QEMU `mps2-an500`); it prints
//! the mean and the largest count over 20 steps and exits 0.

#![no_std]
#![no_main]

use core::panic::PanicInfo;

use cortex_m_rt::entry;
use dynamics::spatial::freeflyer::DualArm;

/// Capacity of the model flown: the 20 speeds of the open chains.
const CAP: usize = 20;
use dynamics::spatial::rows::{SpatialObjective, spatial_augmented_jacobian};
use dynamics::spatial::{SpatialKinematics, spatial_inverse_dynamics};

#[allow(dead_code)]
#[path = "../semihosting.rs"]
mod semihosting;

#[path = "../systick.rs"]
mod systick;

#[path = "../print_count.rs"]
mod print_count;
use print_count::print_count;

#[entry]
fn main() -> ! {
    systick::start();
    let per_count = systick::instructions_per_count();
    let Ok(ff) = DualArm::<CAP>::new() else {
        semihosting::print(b"spatial_step: model refused\n\0");
        semihosting::exit(false);
    };
    let m = &ff.model;
    let mut s = DualArm::<CAP>::bent();
    let objectives = [
        SpatialObjective::FrameAcceleration(ff.tips[0]),
        SpatialObjective::FrameAcceleration(ff.tips[1]),
        SpatialObjective::LinearMomentumRate,
        SpatialObjective::AngularMomentumRate,
        SpatialObjective::SpeedRate(ff.arm_speeds[0] + 2),
        SpatialObjective::SpeedRate(ff.arm_speeds[1] + 2),
    ];
    let mut target = nalgebra_free_target();
    let (mut total, mut max, mut steps) = (0u64, 0u64, 0u64);
    let mut check = 0.0f64;
    for i in 0..20u32 {
        // A different state and target each step: speeds and tip accelerations that vary.
        let x = f64::from(i) * 0.01;
        for k in 0..20 {
            s.u[k] = 0.1 * x * (k as f64 - 10.0) / 10.0;
        }
        target[3] = 0.2 + x;
        let start = systick::now();
        let k = SpatialKinematics::new(m, &s);
        let Ok(js) = spatial_augmented_jacobian(m, &k, &objectives) else {
            semihosting::exit(false);
        };
        let Ok(udot) = js.solve(&target) else {
            semihosting::print(b"spatial_step: singular\n\0");
            semihosting::exit(false);
        };
        let tau = spatial_inverse_dynamics(m, &k, &udot, &[]).tau;
        let counts = systick::elapsed(start, systick::now());
        check += tau[6];
        let n = u64::from(counts) * per_count;
        total += n;
        max = max.max(n);
        steps += 1;
    }
    if per_count == 0 || !check.is_finite() {
        semihosting::print(
            b"spatial_step: no instruction counting (run under -icount shift=0)\n\0",
        );
        semihosting::exit(false);
    }
    print_count(
        b"spatial_step: instructions per step, mean \0",
        total / steps,
    );
    print_count(b"spatial_step: instructions per step, max \0", max);
    semihosting::exit(true)
}

fn nalgebra_free_target() -> dynamics::SVector<f64, CAP> {
    let mut t = dynamics::SVector::<f64, CAP>::zeros();
    for r in 0..12 {
        t[r] = 0.1 * (r as f64 - 6.0) / 6.0;
    }
    t
}

#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    semihosting::print(b"spatial_step: panic\n\0");
    semihosting::exit(false)
}
