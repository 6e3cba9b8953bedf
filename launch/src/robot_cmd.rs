//! The commands about a robot: `quadvtc robot` (what the loader derived from its URDF) and
//! `quadvtc init` (the configuration derived from it, to edit).

use anyhow::{Context, Result};
use quadvtc_shared::robot::{RangeSource, RobotModel};
use quadvtc_shared::run::derived::{DerivedConfig, Source};
use std::path::{Path, PathBuf};

/// `quadvtc robot`: what the loader derived from a URDF.
pub fn describe(robot: &RobotModel) -> Result<()> {
    println!("robot '{}' from {}", robot.name, robot.source.display());
    println!("  body link '{}': {:.3} kg; total {:.3} kg", robot.root_link, robot.body_mass, robot.total_mass);
    for leg in &robot.legs {
        let o = leg.frame.origin * 1e3;
        println!(
            "  leg {}: joints {}, {}, {}; L1 {:.2} mm, L2 {:.2} mm, L3 {:.2} mm; leg frame origin ({:.1}, {:.1}, {:.1}) mm, {}",
            leg.id,
            leg.joint_names[0],
            leg.joint_names[1],
            leg.joint_names[2],
            leg.lengths.l1 * 1e3,
            leg.lengths.l2 * 1e3,
            leg.lengths.l3 * 1e3,
            o.x,
            o.y,
            o.z,
            if leg.frame.handedness() > 0.0 { "right-handed" } else { "mirrored" }
        );
        let (lo, hi) = (leg.limits.lower.map(f64::to_degrees), leg.limits.upper.map(f64::to_degrees));
        println!(
            "         paper = sign x urdf angle, signs {:?}; limits (paper) side [{:.1}, {:.1}], hip [{:.1}, {:.1}], knee [{:.1}, {:.1}] deg; effort {:?} N·m; foot radius {:.1} mm",
            leg.joint_sign, lo.x, hi.x, lo.y, hi.y, lo.z, hi.z, leg.effort_limit, leg.foot_radius * 1e3
        );
        let roles = ["side-swing", "hip", "knee"];
        for (k, lo, hi) in leg.unlimited_joints() {
            let from = match leg.range_source[k] {
                RangeSource::RoleDefault => "the default for its role (docs/robots.md, \"Continuous joints\")",
                RangeSource::Config => "robot.joint_limits_deg",
                RangeSource::Urdf => "the URDF",
            };
            println!(
                "         {} joint {} is continuous (no position limits in the URDF, none in the physics): feasibility checks assume [{:.1}, {:.1}] deg (URDF angle) from {from}",
                roles[k],
                leg.joint_names[k],
                lo.to_degrees(),
                hi.to_degrees()
            );
        }
        let l = &leg.lengths;
        if l.knee == quadvtc_shared::paper::kinematics::KneeBend::Positive {
            println!("         knee bends to positive angles (its whole range is there): inverse kinematics takes that solution");
        }
        if !l.is_straight() {
            println!(
                "         offsets (general D-H): hip axis a1 {:.2} mm along the leg from the side-swing axis, thigh at {:.3} deg, shank {:.3} deg from the thigh at zero angles",
                l.a1 * 1e3,
                l.offset2.to_degrees(),
                l.offset3.to_degrees()
            );
        }
    }
    let per_weight = quadvtc_shared::run::rules::effort_per_weight_torque(robot);
    let share = quadvtc_shared::run::rules::damping_cap_share(robot);
    println!(
        "  smallest effort limit {:.2} times the weight's torque m·g·L: damping derived at most {}the lightest joint's I/dt{}",
        per_weight,
        if share == 1.0 { String::new() } else { format!("{share} of ") },
        if share == 1.0 { "" } else { " (limits no motor has do not bound the law at its stability limit)" }
    );
    let rules = quadvtc_shared::run::rules::Rules::default();
    let stance = rules.stance(robot);
    if let Some(share) = stance.effort_share {
        println!(
            "  trot stance at the derived height {:.1} mm ({:.3} of the leg{}), a diagonal pair carrying the weight: side swing {:.0} %, hip {:.0} %, knee {:.0} % of the effort limit",
            stance.body_height * 1e3,
            stance.per_leg,
            if stance.raised {
                format!(
                    ", raised from {:.3} so that no hip or knee takes more than {:.0} %",
                    rules.stance_height_per_leg,
                    rules.max_stance_effort_share * 100.0
                )
            } else {
                String::new()
            },
            share[0] * 100.0,
            share[1] * 100.0,
            share[2] * 100.0
        );
    }
    Ok(())
}

pub(crate) fn refuse_existing(out: &Path) -> Result<()> {
    if out.exists() {
        anyhow::bail!("{}: exists; init does not overwrite a config (remove it or pick another --out)", out.display());
    }
    Ok(())
}

/// `quadvtc init`: the derived configuration of `urdf`, written to `out`, and what was derived.
pub fn init(urdf: &Path, out: &Path, package_paths: &[PathBuf]) -> Result<()> {
    refuse_existing(out)?;
    let derived = DerivedConfig::for_urdf(urdf)?.with_package_paths(package_paths);
    let header = format!(
        "# quadvtc configuration for {}, written by `quadvtc init`.\n# Values marked \"from the URDF\" were derived from the robot (docs: shared/src/run/derived.rs); edit any\n# of them. A config file may also hold only what it changes.\n\n",
        urdf.display()
    );
    let mut text = header + &derived.text();
    text += &continuous_joint_ranges(&RobotModel::from_urdf_file_with_packages(urdf, package_paths)?);
    // Checked before it is written: what init writes, run loads.
    derived.load(out)?;
    std::fs::write(out, text).with_context(|| format!("cannot write {}", out.display()))?;
    let from_urdf: Vec<&String> = derived.sources.iter().filter(|(_, s)| **s == Source::Urdf).map(|(k, _)| k).collect();
    eprintln!(
        "quadvtc init: wrote {}; derived from the URDF: {}",
        out.display(),
        from_urdf.iter().map(|k| k.as_str()).collect::<Vec<_>>().join(", ")
    );
    Ok(())
}

/// A commented `[robot.joint_limits_deg]` with the ranges assumed for the robot's continuous
/// joints, to edit (empty when it has none).
pub(crate) fn continuous_joint_ranges(robot: &RobotModel) -> String {
    let mut lines = Vec::new();
    for leg in &robot.legs {
        for (k, lo, hi) in leg.unlimited_joints() {
            lines.push(format!("# {} = [{:.1}, {:.1}]\n", leg.joint_names[k], lo.to_degrees(), hi.to_degrees()));
        }
    }
    if lines.is_empty() {
        return String::new();
    }
    format!(
        "\n# The URDF's continuous joints have no position limits; the feasibility checks assume these\n# ranges (URDF angle, deg; docs/robots.md, \"Continuous joints\"). Uncomment to change them.\n# [robot.joint_limits_deg]\n{}",
        lines.concat()
    )
}
