//! `quadvtc workspace`: the Monte Carlo leg workspace (paper section 3.3, Fig. 11) and whether
//! the configured gait stays inside the joint limits.

use crate::cli::{default_asset, load_robot, PackagePath};
use anyhow::{Context, Result};
use nalgebra::Vector3;
use quadvtc_shared::config::Config;
use quadvtc_shared::paper::kinematics::{foot_position_in_leg_frame, JointAngles};
use quadvtc_shared::paper::posture::NominalStance;
use quadvtc_shared::paper::workspace::{gait_feasibility, planned_foot_in_body, sample_workspace, BoundingBox};
use quadvtc_shared::robot::{LegId, LegModel};
use std::io::Write;
use std::path::{Path, PathBuf};

pub fn workspace(
    samples: Option<usize>,
    seed: Option<u64>,
    out: &Path,
    leg_id: LegId,
    config: Option<PathBuf>,
    urdf: Option<PathBuf>,
    packages: &PackagePath,
) -> Result<()> {
    let config_path = config.unwrap_or_else(|| default_asset("assets/quadvtc.toml"));
    let config = Config::load(&config_path)?;
    let mut packages = packages.clone();
    packages.dirs.extend(config.package_paths.iter().cloned());
    let robot = load_robot(Some(urdf.as_deref().unwrap_or(&config.urdf)), &packages)?;
    let samples = samples.unwrap_or(config.workspace.samples);
    if samples == 0 {
        anyhow::bail!("--samples must be at least 1");
    }
    let seed = seed.unwrap_or(config.workspace.seed);
    let leg = robot.leg(leg_id);

    let points = sample_workspace(&leg.lengths, &leg.limits, samples, seed);
    std::fs::create_dir_all(out).with_context(|| format!("cannot create the output directory {}", out.display()))?;
    let csv_path = out.join("workspace.csv");
    write_workspace_csv(&csv_path, &points, leg, seed)?;

    // The configured gait's foot path, in the same leg frame, drawn over the cloud.
    let stance = NominalStance::below_hips(&robot, config.body_height);
    let trot = config.gait_schedule();
    let path: Vec<Vector3<f64>> = (0..200)
        .map(|k| {
            let t = config.gait.period * k as f64 / 200.0 - trot.phase_offset(leg_id) * config.gait.period;
            leg.frame.point_to_leg(&planned_foot_in_body(&stance, &trot, leg_id, t))
        })
        .collect();
    let png_path = out.join("workspace.png");
    crate::plot::workspace_figure(&png_path, &points, &path, leg_id)?;

    let bounds = BoundingBox::of(&points).expect("at least one sample");
    println!("workspace of leg {leg_id}: {samples} samples, seed {seed}, leg frame {{0}}");
    for (axis, k) in [("x0", 0), ("y0", 1), ("z0", 2)] {
        println!("  {axis}: [{:9.4}, {:9.4}] mm", bounds.min[k] * 1e3, bounds.max[k] * 1e3);
    }
    let gait = config.gait;
    print!(
        "gait S = {:.1} mm, H = {:.1} mm, T = {} s, duty {}: ",
        gait.step_length * 1e3,
        gait.step_height * 1e3,
        gait.period,
        gait.duty
    );
    match gait_feasibility(&robot, &stance, &trot, config.workspace.feasibility_samples) {
        Ok(m) => println!(
            "feasible on all legs; smallest joint-limit margin {:.3} deg ({} joint of leg {} at {:.3} s into its cycle)",
            m.margin.to_degrees(),
            m.joint,
            m.leg,
            m.cycle_time
        ),
        Err(e) => println!("INFEASIBLE: {e}"),
    }
    println!("wrote {} and {}", csv_path.display(), png_path.display());
    Ok(())
}

fn write_workspace_csv(path: &Path, points: &[Vector3<f64>], leg: &LegModel, seed: u64) -> Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    // Regenerate the angles with the same seed so each row carries its joint configuration.
    let mut rng = quadvtc_shared::paper::rng::SplitMix64::new(seed);
    writeln!(w, "side_swing_deg,hip_deg,knee_deg,x_mm,y_mm,z_mm")?;
    for p in points {
        let q = JointAngles::from_fn(|i, _| rng.uniform(leg.limits.lower[i], leg.limits.upper[i]));
        debug_assert!((foot_position_in_leg_frame(&leg.lengths, &q) - p).norm() < 1e-12);
        let (d, m) = (q.map(f64::to_degrees), p * 1e3);
        writeln!(w, "{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}", d.x, d.y, d.z, m.x, m.y, m.z)?;
    }
    w.flush()?;
    Ok(())
}
