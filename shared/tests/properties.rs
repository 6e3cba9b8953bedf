//! Property tests over the parsers (configuration TOML, URDF) and the sample validation: hostile
//! input never panics, and every refusal names the file (or the field and index) it refers to.

use proptest::prelude::*;
use quadvtc_shared::config::Config;
use quadvtc_shared::data::messages::{Estimate, Sensors};
use quadvtc_shared::robot::RobotModel;
use std::path::{Path, PathBuf};

fn asset(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().join(relative)
}

/// Values a hostile or careless hand might write into a TOML value or a URDF attribute.
fn junk() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("1e999".to_string()),
        Just("-1".to_string()),
        Just("0".to_string()),
        Just("\"text\"".to_string()),
        Just("[]".to_string()),
        Just("true".to_string()),
        Just("{}".to_string()),
        Just("".to_string()),
        any::<f64>().prop_map(|v| format!("{v:e}")),
        any::<i64>().prop_map(|v| v.to_string()),
        "[ -~]{0,12}",
    ]
}

fn config_text() -> String {
    std::fs::read_to_string(asset("assets/quadvtc.toml")).unwrap()
}

fn urdf_text() -> String {
    std::fs::read_to_string(asset("assets/quadvtc.urdf")).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn a_config_with_one_value_replaced_is_parsed_or_refused_by_name(line_pick in any::<prop::sample::Index>(), value in junk()) {
        let text = config_text();
        let lines: Vec<&str> = text.lines().collect();
        let assignments: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].contains('=') && !lines[i].trim_start().starts_with('#')).collect();
        let i = assignments[line_pick.index(assignments.len())];
        let key = lines[i].split('=').next().unwrap().trim().to_string();
        let mutated: Vec<String> = lines.iter().enumerate().map(|(j, l)| if j == i { format!("{key} = {value}") } else { l.to_string() }).collect();
        let file = Path::new("/cfg/quadvtc.toml");
        match Config::parse(&mutated.join("\n"), file) {
            Ok(c) => {
                prop_assert!(c.duration.is_finite() && c.control_rate.is_finite() && c.body_height.is_finite());
                prop_assert!(c.gait.step_length.is_finite() && c.gait.period.is_finite());
            }
            Err(e) => prop_assert!(e.to_string().contains("/cfg/quadvtc.toml"), "{e}"),
        }
    }

    #[test]
    fn arbitrary_text_is_never_a_panic(text in "(?s).{0,400}") {
        let _ = Config::parse(&text, Path::new("x.toml"));
        let _ = RobotModel::from_urdf_str(&text, Path::new("x.urdf"));
    }

    #[test]
    fn a_urdf_with_one_number_replaced_or_cut_short_is_loaded_or_refused_by_name(pick in any::<prop::sample::Index>(), value in junk(), cut in any::<prop::sample::Index>(), truncate in any::<bool>()) {
        let text = urdf_text();
        let mutated = if truncate {
            let mut end = cut.index(text.len());
            while !text.is_char_boundary(end) {
                end -= 1;
            }
            text[..end].to_string()
        } else {
            // Replace the n-th quoted attribute value.
            let quotes: Vec<usize> = text.match_indices('"').map(|(i, _)| i).collect();
            let k = pick.index(quotes.len() / 2) * 2;
            format!("{}\"{}\"{}", &text[..quotes[k]], value.replace('"', ""), &text[quotes[k + 1] + 1..])
        };
        if let Err(e) = RobotModel::from_urdf_str(&mutated, Path::new("/robots/wild.urdf")) {
            prop_assert!(e.to_string().contains("/robots/wild.urdf"), "{e}");
        }
    }

    #[test]
    fn a_sensor_sample_is_valid_exactly_when_every_number_is_finite(
        angles in prop::array::uniform12(prop::num::f64::ANY),
        rates in prop::array::uniform12(prop::num::f64::ANY),
        gyro in prop::array::uniform3(prop::num::f64::ANY),
        accel in prop::array::uniform3(prop::num::f64::ANY),
    ) {
        let s = Sensors { joint_angles: angles, joint_rates: rates, gyro, accel, ..Sensors::default() };
        let fields: [(&str, &[f64]); 4] = [("joint_angles", &angles), ("joint_rates", &rates), ("gyro", &gyro), ("accel", &accel)];
        let first_bad = fields.iter().find_map(|(name, v)| v.iter().position(|x| !x.is_finite()).map(|i| (*name, i)));
        match (s.to_reading(), first_bad) {
            (Ok(_), None) => {}
            (Err(e), Some((field, index))) => {
                prop_assert_eq!(e.field, field);
                prop_assert_eq!(e.index, index);
            }
            (r, bad) => prop_assert!(false, "{r:?} for first non-finite {bad:?}"),
        }
    }

    #[test]
    fn an_estimate_is_valid_when_finite_with_a_usable_quaternion(q in prop::array::uniform4(prop::num::f64::ANY), h in prop::num::f64::ANY) {
        let e = Estimate { attitude_xyzw: q, body_height: h, ..Estimate::default() };
        let finite = q.iter().all(|v| v.is_finite()) && h.is_finite();
        // The norm without overflow or underflow (as hypot does).
        let scale = q.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let norm = if scale > 0.0 { scale * q.iter().map(|v| (v / scale).powi(2)).sum::<f64>().sqrt() } else { 0.0 };
        match e.to_state() {
            Ok(s) => {
                prop_assert!(finite && norm >= 1e-6, "accepted {q:?}");
                prop_assert!((s.attitude.norm() - 1.0).abs() < 1e-9, "{q:?} gave {:?}", s.attitude);
            }
            Err(_) => prop_assert!(!finite || norm < 1e-6, "refused a usable {q:?}"),
        }
    }
}
