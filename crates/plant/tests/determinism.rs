//! Same inputs and seed give bit-identical runs.

mod common;

use common::{TestRng, body_bits, plant_with, scenario};
use fsw::hw::ActuatorFrame;
use plant::{CupSpec, ObjectSpec, Plant, PlantConfig, PoseSpec, TableSpec};

fn bits(p: &Plant) -> Vec<u64> {
    let mut b = body_bits(p);
    b.extend([p.gas().mass, p.battery().energy].map(f64::to_bits));
    b
}

fn run(seed: u64) -> (Vec<u64>, Vec<fsw::hw::SensorFrame>) {
    let mut sc = scenario();
    sc.table = TableSpec::default();
    sc.objects.push(ObjectSpec {
        name: "target".into(),
        mass: 2.0,
        inertia: 0.02,
        radius: 0.1,
        pose: PoseSpec {
            x: 0.9,
            y: 0.3,
            theta: 0.2,
        },
        velocity: plant::TwistSpec {
            vx: -0.01,
            vy: 0.0,
            omega: 0.05,
        },
        cups: vec![CupSpec {
            position: [0.0, 0.05],
        }],
    });
    let mut p = plant_with(
        &sc,
        &PlantConfig {
            seed,
            ..PlantConfig::default()
        },
    );
    let mut rng = TestRng(99);
    let mut frames = Vec::new();
    let mut cmd = ActuatorFrame::SAFE;
    for k in 0..10_000u32 {
        if k % 20 == 0 {
            cmd.motor_dac = core::array::from_fn(|_| (rng.signed() * 800.0) as i16);
            cmd.valves = (rng.next_f64() * 256.0) as u8 & 0b0101_0101;
            cmd.gripper_extend = u8::from(k > 5000);
        }
        cmd.seq = k;
        frames.push(p.step(&cmd));
    }
    (bits(&p), frames)
}

#[test]
fn same_inputs_same_seed_bit_identical_after_10000_steps() {
    let (a, fa) = run(7);
    let (b, fb) = run(7);
    assert_eq!(a, b);
    assert_eq!(fa, fb);
    // A different seed changes the sensor noise, not the physics.
    let (c, fc) = run(8);
    assert_eq!(a, c);
    assert_ne!(fa, fc);
}
