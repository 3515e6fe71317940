//! Published robot descriptions as spatial models: the KUKA LBR iiwa (7-DoF), the UR5 (6-DoF)
//! and a dual-arm free flyer of two iiwas on a 6-DoF base. Each against figures that do not
//! come from the loader: the zero-pose tool positions from the vendors' published link lengths,
//! the URDF's own total mass, and the recursion against the mass-matrix method.

use std::path::PathBuf;

use dynamics::spatial::{
    SpatialInertial, SpatialKinematics, SpatialState, spatial_inverse_dynamics,
    spatial_mass_matrix_method,
};
use dynamics_urdf::{RootJoint, UrdfErrorKind, UrdfModel, build, graft, load, parse, read};
use nalgebra::{Isometry3, SVector, Vector3};

fn asset(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../assets/urdf")
        .join(name)
}

/// SplitMix64 draws in [-1, 1).
struct Seeded(u64);

impl Seeded {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        2.0 * (((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }
}

/// Worst relative gap between the recursion and the mass-matrix method over 200 random states.
fn recursion_vs_mass_matrix<const N: usize>(m: &UrdfModel<N>, seed: u64) -> f64 {
    let mut rng = Seeded(seed);
    let mut worst = 0.0f64;
    for _ in 0..200 {
        let mut s = SpatialState::<N>::at_rest(Isometry3::new(
            Vector3::new(rng.next(), rng.next(), rng.next()),
            Vector3::new(rng.next(), rng.next(), rng.next()),
        ));
        let mut udot = SVector::<f64, N>::zeros();
        for k in 0..m.model.dofs() {
            s.q[k] = 2.0 * rng.next();
            s.u[k] = rng.next();
            udot[k] = 2.0 * rng.next();
        }
        let k = SpatialKinematics::new(&m.model, &s);
        let a = spatial_inverse_dynamics(&m.model, &k, &udot, &[]).tau;
        let b = spatial_mass_matrix_method(&m.model, &k, &udot, &[]);
        let scale = b.amax().max(1e-9);
        worst = worst.max((a - b).amax() / scale);
    }
    worst
}

fn tool_at_zero<const N: usize>(m: &UrdfModel<N>, link: &str) -> Vector3<f64> {
    let k = SpatialKinematics::new(&m.model, &SpatialState::at_rest(Isometry3::identity()));
    k.origin[m.body(link).unwrap()]
}

#[test]
fn iiwa_loads_with_its_published_lengths_and_masses() {
    let m: UrdfModel<8> = load(
        &asset("kuka_iiwa.urdf"),
        RootJoint::Fixed(Isometry3::identity()),
    )
    .unwrap();
    assert_eq!((m.model.n_bodies(), m.model.dofs()), (8, 7));
    // Straight up at zero: 0.1575 + 0.2025 + 0.2045 + 0.2155 + 0.1845 + 0.2155 + 0.081 m.
    let tip = tool_at_zero(&m, "lbr_iiwa_link_7");
    // 1e-9, not 1e-12: the file's π/2 is 1.57079632679, 5e-12 rad short.
    assert!(
        (tip - Vector3::new(0.0, 0.0, 1.261)).amax() < 1e-9,
        "{tip:?}"
    );
    let mass = m.model.total_mass();
    assert!((mass - (4.0 + 4.0 + 3.0 + 2.7 + 1.7 + 1.8 + 0.3)).abs() < 1e-12);
    let e = recursion_vs_mass_matrix(&m, 1);
    println!("iiwa: recursion against mass-matrix method, worst relative {e:.2e}");
    assert!(e < 1e-12);
}

#[test]
fn ur5_tool_at_zero_is_where_the_dh_parameters_put_it() {
    // 11 links: world, base_link, the six moving ones, ee_link, base, tool0.
    let m: UrdfModel<12> = load(
        &asset("ur5_robot.urdf"),
        RootJoint::Fixed(Isometry3::identity()),
    )
    .unwrap();
    assert_eq!(m.model.dofs(), 6);
    // UR5 DH: d1 = 0.089159, a2 = 0.425, a3 = 0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823,
    // in the URDF's base_link frame (x along the arm at zero, y the shoulder offsets).
    let tool = tool_at_zero(&m, "tool0");
    let expect = Vector3::new(0.425 + 0.39225, 0.10915 + 0.0823, 0.089159 - 0.09465);
    assert!((tool - expect).amax() < 1e-9, "{tool:?} vs {expect:?}");
    let robot = read(&asset("ur5_robot.urdf")).unwrap();
    let urdf_mass: f64 = robot.links.iter().map(|l| l.inertial.mass.value).sum();
    assert!((m.model.total_mass() - urdf_mass).abs() < 1e-12);
    let e = recursion_vs_mass_matrix(&m, 2);
    println!("UR5: recursion against mass-matrix method, worst relative {e:.2e}");
    assert!(e < 1e-12);
}

#[test]
fn dual_iiwa_free_flyer_has_twenty_speeds_and_conserves_its_figures() {
    let iiwa = read(&asset("kuka_iiwa.urdf")).unwrap();
    let base = r#"<robot name="bus"><link name="bus"><inertial><mass value="150"/>
        <inertia ixx="12.5" ixy="0" ixz="0" iyy="17" iyz="0" izz="20.5"/></inertial></link></robot>"#;
    let bus = parse(base, "bus").unwrap();
    let mut m: UrdfModel<24> = build(&bus, "bus", RootJoint::Free).unwrap();
    for (side, prefix) in [(1.0, "left_"), (-1.0, "right_")] {
        let mount = Isometry3::new(
            Vector3::new(0.5, 0.3 * side, 0.0),
            Vector3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0),
        );
        graft(&mut m, 0, mount, &iiwa, "kuka_iiwa.urdf", prefix).unwrap();
    }
    assert_eq!(m.model.dofs(), 20);
    assert!(m.speed("right_lbr_iiwa_joint_7").is_some());
    assert!((m.model.total_mass() - (150.0 + 2.0 * 17.5)).abs() < 1e-12);
    let e = recursion_vs_mass_matrix(&m, 3);
    println!("dual-iiwa free flyer: recursion against mass-matrix method, worst relative {e:.2e}");
    assert!(e < 1e-12);
}

#[test]
fn bad_descriptions_are_refused_with_the_file_the_element_and_the_reason() {
    let missing = load::<8>(&asset("no_such.urdf"), RootJoint::Free).unwrap_err();
    assert!(missing.to_string().contains("no_such.urdf"), "{missing}");
    let garbled = parse("<robot name=\"x\"><link name=", "garbled.urdf").unwrap_err();
    assert!(matches!(garbled.kind, UrdfErrorKind::Parse(_)));
    assert!(
        garbled.to_string().starts_with("garbled.urdf: "),
        "{garbled}"
    );
    let negative = parse(
        r#"<robot name="x"><link name="a"><inertial><mass value="-1"/>
        <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#,
        "neg.urdf",
    )
    .unwrap();
    let e = build::<8>(&negative, "neg.urdf", RootJoint::Free).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("neg.urdf") && text.contains("'a'") && text.contains("mass"),
        "{text}"
    );
    let unphysical = parse(
        r#"<robot name="x"><link name="a"/><link name="b"><inertial><mass value="1"/>
        <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="3"/></inertial></link>
        <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
        <limit effort="1" lower="-1" upper="1" velocity="1"/></joint></robot>"#,
        "tri.urdf",
    )
    .unwrap();
    let e = build::<4>(
        &unphysical,
        "tri.urdf",
        RootJoint::Fixed(Isometry3::identity()),
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("'b'") && e.to_string().contains("inertia"),
        "{e}"
    );
    let floating = parse(
        r#"<robot name="x"><link name="a"/><link name="b"/>
        <joint name="f" type="floating"><parent link="a"/><child link="b"/></joint></robot>"#,
        "float.urdf",
    )
    .unwrap();
    let e = build::<8>(&floating, "float.urdf", RootJoint::Free).unwrap_err();
    assert!(
        matches!(e.kind, UrdfErrorKind::UnsupportedJoint { .. }),
        "{e}"
    );
    let two_roots = parse(
        r#"<robot name="x"><link name="a"/><link name="b"/></robot>"#,
        "two.urdf",
    )
    .unwrap();
    let e = build::<8>(&two_roots, "two.urdf", RootJoint::Free).unwrap_err();
    assert!(e.to_string().contains("2 (a, b)"), "{e}");
    let small = build::<4>(
        &read(&asset("kuka_iiwa.urdf")).unwrap(),
        "kuka_iiwa.urdf",
        RootJoint::Free,
    );
    assert!(small.is_err(), "20 speeds do not fit in 4");
    let _ = SpatialInertial::new(1.0, Vector3::zeros(), Vector3::new(1.0, 1.0, 1.0));
}
