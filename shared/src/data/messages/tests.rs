//! Unit tests of [`super`]: stamps, round trips, sizes, non-finite fields named.

use super::*;

#[test]
fn a_topic_stamps_its_samples_in_sequence_and_a_lost_one_leaves_a_gap() {
    let mut stamp = SeqStamp::default();
    let first = stamp.stamp(Estimate::default(), 5, 0.005, 11);
    assert_eq!(first.header, Header { seq: 0, tick: 5, sim_time: 0.005, send_time_ns: 11 });
    stamp.skip();
    assert_eq!(stamp.stamp(Estimate::default(), 7, 0.007, 0).header.seq, 2);
}

#[test]
fn type_names_are_explicit_and_distinct() {
    let names = unsafe {
        [
            Sensors::type_name(),
            Truth::type_name(),
            Estimate::type_name(),
            Setpoint::type_name(),
            Command::type_name(),
            Telemetry::type_name(),
            VelocityCommand::type_name(),
        ]
    };
    assert_eq!(names[0], "quadvtc::Sensors");
    let unique: std::collections::BTreeSet<_> = names.iter().collect();
    assert_eq!(unique.len(), names.len());
}

#[test]
fn sizes_are_fixed_and_small() {
    // A 1 kHz topic's sample must fit comfortably in one shared-memory chunk.
    for (name, size) in [
        ("Sensors", std::mem::size_of::<Sensors>()),
        ("Truth", std::mem::size_of::<Truth>()),
        ("Estimate", std::mem::size_of::<Estimate>()),
        ("Setpoint", std::mem::size_of::<Setpoint>()),
        ("Command", std::mem::size_of::<Command>()),
        ("Telemetry", std::mem::size_of::<Telemetry>()),
    ] {
        assert!(size <= 1024, "{name} is {size} bytes");
    }
    assert_eq!(std::mem::size_of::<Header>(), 32);
}

#[test]
fn non_finite_fields_are_named() {
    let mut s = Sensors::default();
    s.joint_rates[5] = f64::NAN;
    let e = s.to_reading().unwrap_err();
    assert_eq!((e.field, e.index), ("joint_rates", 5));
    assert!(e.to_string().contains("Sensors sample: joint_rates[5] = NaN"));
    let zero_quaternion = Estimate::default();
    assert_eq!(zero_quaternion.to_state().unwrap_err().field, "attitude_xyzw");
}

#[test]
fn estimate_round_trips() {
    let state = StateEstimate {
        attitude: UnitQuaternion::from_euler_angles(0.01, -0.02, 0.3),
        angular_rate: Vector3::new(0.1, 0.2, 0.3),
        velocity: Vector3::new(0.06, 0.0, 0.0),
        height: 0.2,
        contacts: [true, false, false, true],
        ground_normal: Vector3::new(0.1, 0.0, 1.0).normalize(),
    };
    let back = Estimate::from_state(Header::default(), &state).to_state().unwrap();
    assert!((back.attitude.angle_to(&state.attitude)) < 1e-12);
    assert_eq!(back.contacts, state.contacts);
}
