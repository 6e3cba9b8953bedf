//! The robot model from URDF: the D-H derivation against the URDF's own joint chain, a second
//! robot from the wild, and malformed files.

use nalgebra::Vector3;
use quadvtc_shared::paper::kinematics::LegLengths;
use quadvtc_shared::paper::rng::SplitMix64;
use quadvtc_shared::robot::{LegId, RobotModel};
use quadvtc_tests::{repo_file, temp_dir};
use std::path::Path;

/// FK by composing the URDF's joint origins and axes equals the analytic D-H FK on every leg.
fn check_dh_against_urdf_chain(robot: &RobotModel) -> f64 {
    let mut rng = SplitMix64::new(99);
    let mut worst = 0.0f64;
    for id in LegId::ALL {
        let leg = robot.leg(id);
        for _ in 0..2000 {
            let q_urdf = Vector3::from_fn(|_, _| rng.uniform(-std::f64::consts::PI, std::f64::consts::PI));
            let by_chain = robot.foot_position_by_urdf_chain(id, &q_urdf);
            let by_dh = leg.foot_position_in_body(&leg.paper_from_urdf(&q_urdf));
            worst = worst.max((by_chain - by_dh).norm());
        }
    }
    assert!(worst <= 1e-9, "{}: D-H vs URDF chain worst error {worst} m", robot.name);
    worst
}

#[test]
fn shipped_robot_dh_matches_urdf_chain() {
    let robot = RobotModel::from_urdf_file(&repo_file("assets/quadvtc.urdf")).unwrap();
    for leg in &robot.legs {
        let LegLengths { l1, l2, l3, .. } = leg.lengths;
        assert!(leg.lengths.is_straight());
        assert!(
            (l1 - 0.0439).abs() < 1e-12 && (l2 - 0.110).abs() < 1e-12 && (l3 - 0.110).abs() < 1e-12,
            "{:?}",
            leg.lengths
        );
    }
    check_dh_against_urdf_chain(&robot);
}

/// Legs whose hip axis is below the side-swing axis and whose knee and foot are offset along and
/// across the leg: the general D-H table's offsets, then FK against the URDF's own chain, IK round
/// trips over the workspace and the Jacobian against finite differences of that chain.
#[test]
fn legs_with_offsets_load_and_their_kinematics_match_the_urdf_chain() {
    let dir = temp_dir("offset-legs");
    let robot =
        RobotModel::from_urdf_file(&quadvtc_tests::offset_legs_urdf(dir.path())).unwrap_or_else(|e| panic!("{e}"));
    for leg in &robot.legs {
        let l = leg.lengths;
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(
            close(l.a1, 0.020)
                && close(l.l1, 0.0479)
                && close(l.l2, 0.110f64.hypot(0.012))
                && close(l.l3, 0.110f64.hypot(0.006)),
            "{}: {l:?}",
            leg.id
        );
        // The thigh leans forward (towards +z0, against the paper's positive hip angle), the shank back.
        let thigh = (-0.012f64).atan2(0.110);
        assert!(close(l.offset2, thigh) && close(l.offset3, 0.006f64.atan2(0.110) - thigh), "{}: {l:?}", leg.id);
    }
    check_dh_against_urdf_chain(&robot);
    let mut rng = SplitMix64::new(7);
    let (mut worst_round_trip, mut worst_jacobian, mut solved) = (0.0f64, 0.0f64, 0);
    for id in LegId::ALL {
        let leg = robot.leg(id);
        for _ in 0..20_000 {
            let q = Vector3::from_fn(|k, _| rng.uniform(leg.limits.lower[k], leg.limits.upper[k]));
            let p = leg.foot_position_in_body(&q);
            // Only the IK's branch is the inverse (knee's D-H angle bent back, leg along +x1).
            if q[2] + leg.lengths.offset3 > -1f64.to_radians()
                || leg.frame.point_to_leg(&p).xy().norm() <= leg.lengths.l1 + 1e-3
            {
                continue;
            }
            let Ok(q_back) = leg.inverse_kinematics_in_body(&p) else { continue };
            solved += 1;
            worst_round_trip = worst_round_trip.max((leg.foot_position_in_body(&q_back) - p).norm());
            // The Jacobian against central differences of the URDF's own chain.
            let h = 1e-6;
            let q_urdf = leg.urdf_from_paper(&q);
            let mut numeric = nalgebra::Matrix3::zeros();
            for k in 0..3 {
                let mut dq = Vector3::zeros();
                dq[k] = h * leg.joint_sign[k];
                numeric.set_column(
                    k,
                    &((robot.foot_position_by_urdf_chain(id, &(q_urdf + dq))
                        - robot.foot_position_by_urdf_chain(id, &(q_urdf - dq)))
                        / (2.0 * h)),
                );
            }
            let j = leg.foot_jacobian_in_body(&q);
            worst_jacobian = worst_jacobian.max((j - numeric).norm() / j.norm());
        }
    }
    println!("offset legs: {solved} IK round trips, worst {worst_round_trip:.2e} m; Jacobian worst relative {worst_jacobian:.2e}");
    assert!(solved > 10_000, "only {solved} samples on the IK's branch");
    assert!(worst_round_trip <= 1e-9, "FK(IK(p)) worst {worst_round_trip} m");
    assert!(
        worst_jacobian <= 1e-7,
        "Jacobian vs finite differences of the URDF chain: worst relative {worst_jacobian}"
    );
}

#[test]
fn robot_from_the_wild_loads_and_fits() {
    let robot =
        RobotModel::from_urdf_file(&repo_file("tests/fixtures/wild_dog.urdf")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(robot.root_link, "trunk");
    for leg in &robot.legs {
        assert!((leg.lengths.l1 - 0.0838).abs() < 1e-12, "{:?}", leg.lengths);
        assert!((leg.lengths.l2 - 0.2).abs() < 1e-12 && (leg.lengths.l3 - 0.21).abs() < 1e-12);
        // Unitree-style axes: all side-swing axes +x, so the mirrored right legs have sign −1.
        let expected_side_sign = if leg.id.is_left() { 1.0 } else { -1.0 };
        assert_eq!(leg.joint_sign, [expected_side_sign, 1.0, 1.0], "{}", leg.id);
        assert!((leg.foot_radius - 0.02).abs() < 1e-12);
    }
    assert_eq!(robot.leg(LegId::Rf).joint_names[0], "FR_hip_joint");
    assert_eq!(robot.leg(LegId::Lh).joint_names[2], "RL_calf_joint");
    // Right-leg side-swing limits [-0.8, 0.8] map to themselves; the calf's [-2.70, -0.92] stays.
    assert!((robot.leg(LegId::Rh).limits.lower.z + 2.70).abs() < 1e-12);
    // Meshes are not needed for the model, but the missing files are reported once.
    assert_eq!(robot.warnings.len(), 1, "{:?}", robot.warnings);
    assert!(robot.warnings[0].contains("package://wild_dog_description/meshes/trunk.dae"));
    check_dh_against_urdf_chain(&robot);
}

/// The shipped URDF with one textual change, written to a temp file and loaded.
fn load_modified(tag: &str, from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(repo_file("assets/quadvtc.urdf")).unwrap();
    assert!(text.contains(from), "the shipped URDF has no `{from}`");
    let dir = temp_dir(tag);
    let path = dir.join("robot.urdf");
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    let error = RobotModel::from_urdf_file(&path).expect_err("the malformed URDF must be refused").to_string();
    assert!(error.contains(&path.display().to_string()), "the error names the file: {error}");
    error
}

#[test]
fn non_numeric_origin_names_file_line_element_and_value() {
    let e = load_modified(
        "nonnumeric",
        r#"<origin xyz="0 0 -0.110" rpy="0 0 0"/>
    <parent link="lf_thigh"/>"#,
        r#"<origin xyz="0 zero -0.110" rpy="0 0 0"/>
    <parent link="lf_thigh"/>"#,
    );
    assert!(
        e.contains("joint 'lf_knee' <origin>") && e.contains("xyz=\"0 zero -0.110\"") && e.contains("line "),
        "{e}"
    );
}

#[test]
fn nan_mass_is_refused() {
    let e = load_modified("nan", r#"<mass value="1.0"/>"#, r#"<mass value="nan"/>"#);
    assert!(e.contains("link 'base_link' <mass>") && e.contains("nan"), "{e}");
}

#[test]
fn leg_with_two_joints_is_refused_naming_the_leg() {
    // Make the knee fixed: the lf leg then has only side swing and hip.
    let e = load_modified(
        "twojoints",
        r#"<joint name="lf_knee" type="revolute">"#,
        r#"<joint name="lf_knee" type="fixed">"#,
    );
    assert!(
        e.contains("joint 'lf_side_swing'") && e.contains("2 revolute joints") && e.contains("expected exactly 3"),
        "{e}"
    );
}

#[test]
fn missing_joint_leaves_three_legs() {
    let text = std::fs::read_to_string(repo_file("assets/quadvtc.urdf")).unwrap();
    let start = text.find(r#"<joint name="rh_side_swing""#).unwrap();
    let end = start + text[start..].find("</joint>").unwrap() + "</joint>".len();
    let dir = temp_dir("missingjoint");
    let path = dir.join("robot.urdf");
    std::fs::write(&path, format!("{}{}", &text[..start], &text[end..])).unwrap();
    let e = RobotModel::from_urdf_file(&path).unwrap_err().to_string();
    // Without the joint the rh links form a second root.
    assert!(e.contains(&path.display().to_string()) && e.contains("root links") && e.contains("rh_side_link"), "{e}");
}

#[test]
fn joint_to_undefined_link_is_named() {
    let e = load_modified("undefinedlink", r#"<child link="lf_shank"/>"#, r#"<child link="lf_shin"/>"#);
    assert!(e.contains("joint 'lf_knee'") && e.contains("'lf_shin' is not defined"), "{e}");
}

#[test]
fn cyclic_links_are_refused() {
    let text = std::fs::read_to_string(repo_file("assets/quadvtc.urdf")).unwrap();
    let cyclic = text.replacen(
        "</robot>",
        r#"<joint name="loop" type="fixed"><parent link="lf_foot"/><child link="base_link"/></joint></robot>"#,
        1,
    );
    let e = RobotModel::from_urdf_str(&cyclic, Path::new("cyclic.urdf")).unwrap_err().to_string();
    assert!(e.starts_with("cyclic.urdf: ") && e.contains("cycle"), "{e}");
}

#[test]
fn crooked_knee_axis_does_not_fit_the_papers_chain() {
    let e = load_modified(
        "crooked",
        r#"<child link="lf_shank"/>
    <axis xyz="0 1 0"/>"#,
        r#"<child link="lf_shank"/>
    <axis xyz="0 1 0.3"/>"#,
    );
    assert!(e.contains("joint 'lf_knee'") && e.contains("not parallel to the hip axis"), "{e}");
}

#[test]
fn not_xml_and_missing_file() {
    let e = RobotModel::from_urdf_str("<robot name=", Path::new("broken.urdf")).unwrap_err().to_string();
    assert!(e.starts_with("broken.urdf: not a valid URDF"), "{e}");
    let e = RobotModel::from_urdf_file(Path::new("/nonexistent/robot.urdf")).unwrap_err().to_string();
    assert!(e.contains("/nonexistent/robot.urdf") && e.contains("cannot read"), "{e}");
}
