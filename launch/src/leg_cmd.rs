//! `quadvtc fk` and `quadvtc ik`: one leg's kinematics at the command line (paper eq. 8 and
//! 9–19), in millimetres and degrees.

use crate::cli::{load_robot, Angles, Frame, LegArgs, RobotArgs};
use anyhow::Result;
use nalgebra::Vector3;
use quadvtc_shared::paper::kinematics::{foot_position_in_leg_frame, inverse_kinematics_in_leg_frame, JointAngles};
use quadvtc_shared::robot::LegModel;

/// An error the user caused with a reachable-or-not question: exit code 2, one line.
pub struct Unreachable(pub String);

impl std::fmt::Debug for Unreachable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::fmt::Display for Unreachable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Unreachable {}

fn finite3(values: &[f64], what: &str) -> Result<Vector3<f64>> {
    let v = Vector3::new(values[0], values[1], values[2]);
    if let Some(bad) = v.iter().find(|c| !c.is_finite()) {
        anyhow::bail!("{what} must be finite numbers, got {bad}");
    }
    Ok(v)
}

fn paper_angles(leg: &LegModel, q: JointAngles, angles: Angles) -> JointAngles {
    match angles {
        Angles::Paper => q,
        Angles::Urdf => leg.paper_from_urdf(&q),
    }
}

pub fn fk(deg: &[f64], args: &LegArgs, robot: &RobotArgs) -> Result<()> {
    let robot = load_robot(robot.urdf.as_deref(), &robot.packages)?;
    let leg = robot.leg(args.leg);
    let q = paper_angles(leg, finite3(deg, "--deg")?.map(f64::to_radians), args.angles);
    let p_leg = foot_position_in_leg_frame(&leg.lengths, &q);
    let p = match args.frame {
        Frame::Leg => p_leg,
        Frame::Body => leg.frame.point_to_body(&p_leg),
    } * 1e3;
    if args.json {
        println!("{}", serde_json::json!({ "foot_mm": [p.x, p.y, p.z] }));
    } else {
        println!(
            "foot of leg {} in the {} frame: ({:.4}, {:.4}, {:.4}) mm",
            args.leg,
            frame_name(args.frame),
            p.x,
            p.y,
            p.z
        );
    }
    Ok(())
}

fn frame_name(frame: Frame) -> &'static str {
    match frame {
        Frame::Leg => "leg {0}",
        Frame::Body => "body",
    }
}

pub fn ik(mm: &[f64], args: &LegArgs, robot: &RobotArgs) -> Result<()> {
    let robot = load_robot(robot.urdf.as_deref(), &robot.packages)?;
    let leg = robot.leg(args.leg);
    let target = finite3(mm, "--mm")? * 1e-3;
    let target_leg = match args.frame {
        Frame::Leg => target,
        Frame::Body => leg.frame.point_to_leg(&target),
    };
    let q = inverse_kinematics_in_leg_frame(&leg.lengths, &leg.limits, &target_leg)
        .map_err(|e| anyhow::Error::new(Unreachable(format!("leg {}: {e}", args.leg))))?;
    let q = match args.angles {
        Angles::Paper => q,
        Angles::Urdf => leg.urdf_from_paper(&q),
    }
    .map(f64::to_degrees);
    if args.json {
        println!("{}", serde_json::json!({ "joints_deg": [q.x, q.y, q.z] }));
    } else {
        println!("joints of leg {}: side swing {:.4} deg, hip {:.4} deg, knee {:.4} deg", args.leg, q.x, q.y, q.z);
    }
    Ok(())
}
