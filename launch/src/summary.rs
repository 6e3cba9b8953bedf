//! `summary.json`: a run's figures from its ground truth and estimate (`truth.csv`,
//! `estimate.csv`) and its services' stats files, read as their types.

use crate::run::ProcessOutcome;
use anyhow::Result;
use quadvtc_shared::config::Config;
use quadvtc_shared::logs;
use quadvtc_shared::metrics::{path_length, percentile, run_figures, swing_lifts, EstimateRow, FallCriteria, RunFigures, TruthRow};
use quadvtc_shared::options::{Clock, ControllerKind};
use quadvtc_shared::robot::{LegId, RobotModel};
use quadvtc_shared::stats::{self, ControllerServiceStats, EstimatorServiceStats, PhysicsStats, PlannerServiceStats};
use quadvtc_shared::derived::Source;
use std::collections::BTreeMap;
use std::path::Path;

#[allow(clippy::too_many_arguments)]
pub fn summarise(
    dir: &Path,
    config: &Config,
    sources: &BTreeMap<String, Source>,
    robot: &RobotModel,
    controller: ControllerKind,
    clock: Clock,
    duration: f64,
    wall_s: f64,
    outcomes: &[ProcessOutcome],
) -> Result<serde_json::Value> {
    let truth_rows = logs::read_truth(&dir.join("truth.csv"))?;
    let truth: Vec<TruthRow> = truth_rows
        .iter()
        .map(|r| TruthRow { time: r.time_s, position: r.position_m, roll_deg: r.roll_deg, pitch_deg: r.pitch_deg, yaw_deg: r.yaw_deg })
        .collect();
    // No estimate.csv (an estimator that never started) leaves the estimator's figures empty; a
    // malformed one is an error like a malformed truth.csv.
    let estimate_path = dir.join("estimate.csv");
    let estimate: Vec<EstimateRow> = match estimate_path.exists() {
        true => logs::read_estimates(&estimate_path)?.iter().map(|r| EstimateRow { time: r.time_s, roll_deg: r.roll_deg, pitch_deg: r.pitch_deg, velocity_xy: [r.velocity_mps[0], r.velocity_mps[1]] }).collect(),
        false => Vec::new(),
    };
    let foot_radius = robot.legs.iter().map(|l| l.foot_radius).fold(0.0, f64::max);
    let fall = FallCriteria { min_height: 0.5 * (config.body_height + foot_radius), max_tilt_deg: 30.0 };
    let f: RunFigures = run_figures(&truth, &estimate, config.startup, config.gait.ideal_speed(), fall);
    let physics = stats::read::<PhysicsStats>(dir)?.unwrap_or_default();
    let estimator = stats::read::<EstimatorServiceStats>(dir)?.unwrap_or_default();
    let planner = stats::read::<PlannerServiceStats>(dir)?.unwrap_or_default();
    let controller_stats = stats::read::<ControllerServiceStats>(dir)?.unwrap_or_default();
    // A physics that wrote no stats (it failed) leaves the truth log's length.
    let sim_ticks = if physics.ticks > 0 { physics.ticks } else { truth.len() as u64 };
    let seq_gaps = physics.command_seq_gaps + estimator.sensors_seq_gaps + planner.estimate_seq_gaps + controller_stats.sensors_seq_gaps + controller_stats.setpoint_seq_gaps;
    let sim_seconds = sim_ticks as f64 / config.control_rate;
    // Swing windows follow the gait's clock from the start: a command (it may stand the robot
    // and stop the clock) or a restarted gait moves them, and then there is no figure.
    let swing_lift = if planner.node.commands.scripted + planner.node.commands.live + planner.node.gait_restarts == 0 {
        swing_lift_figures(&truth_rows, config)
    } else {
        serde_json::Value::Null
    };
    let walk_s = (sim_seconds - config.startup).max(1e-9);
    Ok(serde_json::json!({
        "controller": controller.to_string(),
        "clock": clock.to_string(),
        "duration_s": duration,
        "sim_ticks": sim_ticks,
        "fell": f.fell,
        "pitch_p2p_deg": f.pitch_p2p_deg,
        "roll_p2p_deg": f.roll_p2p_deg,
        "yaw_drift_deg": f.yaw_drift_deg,
        "pitch_max_abs_deg": f.pitch_max_abs_deg,
        "roll_max_abs_deg": f.roll_max_abs_deg,
        "travel_m": f.travel_m,
        "ideal_travel_m": f.ideal_travel_m,
        "swing_lift": swing_lift,
        "estimator_attitude_rmse_deg": f.estimator_attitude_rmse_deg,
        "estimator_velocity_rmse_mps": { "vx": f.estimator_velocity_rmse_mps[0], "vy": f.estimator_velocity_rmse_mps[1] },
        // What the velocity commands asked of the body over the walk (the planner's integral of
        // the velocity it stepped with) and what the body did (ground truth; speed = the path's
        // length sampled once a gait period, over the walk's time).
        "command": {
            "heading_change_deg": { "commanded": planner.node.commands.commanded_heading_change_deg, "achieved": f.heading_change_deg },
            "speed_mps": {
                "commanded": planner.node.commands.commanded_distance_m / walk_s,
                "achieved": path_length(&truth, config.startup, config.gait.period) / walk_s,
            },
            "scripted": planner.node.commands.scripted,
            "live": planner.node.commands.live,
            "clamped": planner.node.commands.clamped,
            "timeouts": planner.node.commands.timeouts,
        },
        "latency_us": { "p50": physics.latency_us.p50, "p99": physics.latency_us.p99, "max": physics.latency_us.max },
        "missed_ticks": physics.missed_ticks,
        "seq_gaps": seq_gaps,
        // The safe damping mode, as the controller and the drives recorded it. Entries are
        // episodes; reaction is in ticks from the last fresh input to safe damping (the slowest).
        "safe_mode": {
            "controller_ticks": controller_stats.node.safe_ticks,
            "controller_entries": controller_stats.node.mode_changes.div_ceil(2),
            "controller_reaction_ticks": controller_stats.node.safe_reaction_ticks,
            "physics_ticks": physics.drives.safe_ticks,
            "physics_entries": physics.drives.safe_episodes,
            "physics_reaction_ticks": physics.drives.safe_reaction_ticks,
            "gait_restarts": planner.node.gait_restarts,
        },
        "wall_s": wall_s,
        "realtime_factor": if wall_s > 0.0 { sim_seconds / wall_s } else { 0.0 },
        // Where each configuration value came from: the URDF, the defaults, or a file.
        "config_sources": sources,
        "processes": outcomes.iter().map(|o| serde_json::json!({ "name": o.name.name(), "pid": o.pid, "exit_code": o.exit_code })).collect::<Vec<_>>(),
    }))
}

/// Each leg's swing lifts (`metrics::swing_lifts`) as shares of the planned step height: the
/// smallest, median and largest over the run's swings, and how many.
fn swing_lift_figures(truth: &[logs::TruthRecord], config: &Config) -> serde_json::Value {
    let times: Vec<f64> = truth.iter().map(|r| r.time_s).collect();
    let heights: Vec<[f64; 4]> = truth.iter().map(|r| r.feet_m.map(|p| p[2])).collect();
    let lifts = swing_lifts(&times, &heights, &config.gait_schedule(), config.startup);
    let mut legs = serde_json::Map::new();
    for (leg, lifts) in LegId::ALL.iter().zip(lifts) {
        let mut shares: Vec<f64> = lifts.iter().map(|l| l / config.gait.step_height).collect();
        shares.sort_by(f64::total_cmp);
        let figures = match (shares.first(), shares.last()) {
            (Some(min), Some(max)) => serde_json::json!({ "swings": shares.len(), "min": min, "median": percentile(&shares, 0.5), "max": max }),
            _ => serde_json::json!({ "swings": 0 }),
        };
        legs.insert(leg.name().to_string(), figures);
    }
    serde_json::json!({ "step_height_mm": config.gait.step_height * 1e3, "share_of_step_height": legs })
}
