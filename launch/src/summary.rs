//! `summary.json`: a run's figures from its ground truth and estimate (`truth.csv`,
//! `estimate.csv`) and its services' stats files, read as their types; which processes died,
//! how and at which tick; how far each log and recorded stream reaches.
//!
//! A run always gets one: logs cut short at their end are read up to their last whole row (the
//! bytes left out are named), and a run whose logs give no figures (physics never started) gets
//! the rest, with `figures_error` saying why.

use crate::processes::ProcessOutcome;
use anyhow::Result;
use quadvtc_shared::config::Config;
use quadvtc_shared::data::leftovers::Drained;
use quadvtc_shared::data::logs;
use quadvtc_shared::data::record::{stream_path, StreamFile};
use quadvtc_shared::data::stats::{
    self, BridgeStats, ControllerServiceStats, EstimatorServiceStats, PhysicsStats, PlannerServiceStats,
};
use quadvtc_shared::robot::{LegId, RobotModel};
use quadvtc_shared::run::derived::Source;
use quadvtc_shared::run::ground_figures::ground_figures;
use quadvtc_shared::run::metrics::{
    path_length, percentile, run_figures, swing_lifts, EstimateRow, FallCriteria, RunFigures, TruthRow,
};
use quadvtc_shared::run::options::{Clock, ControllerKind, Role};
use std::collections::BTreeMap;
use std::path::Path;

/// What a run was: where it wrote, what it ran and for how long.
#[derive(Debug, Clone, Copy)]
pub struct RunFacts<'a> {
    pub dir: &'a Path,
    pub config: &'a Config,
    /// Where each setting came from.
    pub sources: &'a BTreeMap<String, Source>,
    pub robot: &'a RobotModel,
    pub controller: ControllerKind,
    pub clock: Clock,
    /// Asked-for simulated time, s.
    pub duration: f64,
    /// Wall time the run took, s.
    pub wall_s: f64,
}

pub fn summarise(run: &RunFacts, outcomes: &[ProcessOutcome], recovered: &[Drained]) -> serde_json::Value {
    let RunFacts { dir, controller, clock, duration, wall_s, .. } = *run;
    let (files, truth, estimate) = read_logs(dir);
    let mut summary = match figures(run, truth, estimate) {
        Ok(figures) => figures,
        Err(e) => serde_json::json!({
            "controller": controller.to_string(),
            "clock": clock.to_string(),
            "duration_s": duration,
            "wall_s": wall_s,
            "figures_error": format!("{e:#}"),
        }),
    };
    if let Ok(Some(b)) = stats::read::<BridgeStats>(dir) {
        summary["bridge"] = serde_json::json!({
            "listen": b.listen,
            "security": b.security,
            "insecure": b.insecure,
            "peers": b.peers,
            "commands_relayed": b.commands_relayed,
            "commands_refused": b.commands_refused,
            "commands_by_peer": b.commands_by_peer,
            "acl_denied_puts": b.acl_denied_puts,
            "acl_unlisted_sessions": b.acl_unlisted_sessions,
        });
    }
    summary["processes"] = outcomes
        .iter()
        .map(|o| serde_json::json!({ "name": o.name, "nodes": o.nodes, "pid": o.pid, "exit_code": o.exit_code, "signal": o.signal }))
        .collect();
    summary["deaths"] = deaths(dir, outcomes).into();
    summary["files"] = files;
    summary["recovered_from_rings"] = recovered
        .iter()
        .filter(|d| d.recovered > 0 || d.cut_bytes > 0)
        .map(|d| serde_json::json!({ "file": relative(dir, &d.file), "writer_pid": d.writer_pid, "values": d.recovered, "cut_bytes": d.cut_bytes }))
        .collect();
    summary
}

/// `path` inside `dir` as a relative path, for the summary.
fn relative(dir: &Path, path: &Path) -> String {
    let dir = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
    path.strip_prefix(&dir).unwrap_or(path).display().to_string()
}

type LogResult<T> = Result<logs::LogRead<T>, logs::LogError>;

/// The two logs read up to a cut at their end, and what each file holds (rows, bytes left out,
/// the last tick; the recorded streams too).
fn read_logs(dir: &Path) -> (serde_json::Value, LogResult<logs::TruthRecord>, Option<LogResult<logs::EstimateRecord>>) {
    let truth = logs::read_truth_up_to_cut(&dir.join("truth.csv"));
    // No estimate.csv (an estimator that never started) leaves the estimator's figures empty.
    let estimate_path = dir.join("estimate.csv");
    let estimate = estimate_path.exists().then(|| logs::read_estimates_up_to_cut(&estimate_path));
    let mut files = serde_json::Map::new();
    fn entry<T>(read: &LogResult<T>, tick: impl Fn(&T) -> u64) -> serde_json::Value {
        match read {
            Ok(r) => {
                serde_json::json!({ "rows": r.rows.len(), "dropped_bytes": r.dropped_bytes, "last_tick": r.rows.last().map(tick) })
            }
            Err(e) => serde_json::json!({ "error": e.to_string() }),
        }
    }
    files.insert("truth.csv".into(), entry(&truth, |r| r.tick));
    if let Some(e) = &estimate {
        files.insert("estimate.csv".into(), entry(e, |r| r.tick));
    }
    for stream in ["sensors", "estimate", "setpoint", "command", "velocity_command"] {
        let path = stream_path(dir, stream);
        if !path.exists() {
            continue;
        }
        let value = match StreamFile::open_up_to_cut(&path) {
            Ok((f, dropped)) => {
                serde_json::json!({ "records": f.len(), "dropped_bytes": dropped, "last_tick": (!f.is_empty()).then(|| f.tick(f.len() - 1)) })
            }
            Err(e) => serde_json::json!({ "error": e.to_string() }),
        };
        files.insert(format!("record/{stream}.qrec"), value);
    }
    (files.into(), truth, estimate)
}

/// The stream that tells the last tick a process published, and the log that does when nothing
/// is recorded.
fn evidence_of(role: Role) -> Option<(&'static str, Option<&'static str>)> {
    match role {
        Role::Physics => Some(("sensors", Some("truth.csv"))),
        Role::Estimator => Some(("estimate", Some("estimate.csv"))),
        Role::Planner => Some(("setpoint", None)),
        Role::Controller => Some(("command", None)),
        Role::Viewer | Role::Bridge => None,
    }
}

/// Every process that did not end cleanly: how, and the last tick it published (its recorded
/// stream, split into the incarnations of a restarted process; else its log).
fn deaths(dir: &Path, outcomes: &[ProcessOutcome]) -> Vec<serde_json::Value> {
    let mut out = Vec::new();
    for (i, o) in outcomes.iter().enumerate() {
        if o.exit_code == Some(0) {
            continue;
        }
        // Which incarnation of its role this was (restarted ones come first in `outcomes`).
        let incarnation = outcomes[..i].iter().filter(|p| p.name == o.name).count();
        // A process of several nodes: the last one's stream (what it published last in a tick).
        let (tick, from) = match o.nodes.last().and_then(|&r| evidence_of(r)) {
            None => (None, "not on the control path".to_string()),
            Some((stream, log)) => {
                let path = stream_path(dir, stream);
                match StreamFile::open_up_to_cut(&path) {
                    Ok((f, _)) => {
                        (f.last_tick_per_incarnation().get(incarnation).copied(), format!("record/{stream}.qrec"))
                    }
                    Err(_) => match log {
                        Some(name) if name == "truth.csv" => (
                            logs::read_truth_up_to_cut(&dir.join(name))
                                .ok()
                                .and_then(|r| r.rows.last().map(|r| r.tick)),
                            name.to_string(),
                        ),
                        Some(name) => (
                            logs::read_estimates_up_to_cut(&dir.join(name))
                                .ok()
                                .and_then(|r| r.rows.last().map(|r| r.tick)),
                            name.to_string(),
                        ),
                        None => (None, "nothing (the run was not recorded)".to_string()),
                    },
                }
            }
        };
        out.push(serde_json::json!({
            "name": o.name,
            "nodes": o.nodes,
            "pid": o.pid,
            "how": o.how(),
            "exit_code": o.exit_code,
            "signal": o.signal,
            "killed_by_launcher": o.killed_by_launcher,
            "last_tick_published": tick,
            "last_tick_from": from,
        }));
    }
    out
}

/// The figures from the logs and the stats files.
fn figures(
    run: &RunFacts,
    truth: LogResult<logs::TruthRecord>,
    estimate: Option<LogResult<logs::EstimateRecord>>,
) -> Result<serde_json::Value> {
    let RunFacts { dir, config, sources, robot, controller, clock, duration, wall_s } = *run;
    let truth_rows = truth?.rows;
    if truth_rows.is_empty() {
        anyhow::bail!("{}: no rows (physics never stepped)", dir.join("truth.csv").display());
    }
    let truth: Vec<TruthRow> = truth_rows.iter().map(TruthRow::from).collect();
    // A malformed estimate.csv is an error like a malformed truth.csv.
    let estimate: Vec<EstimateRow> = match estimate {
        Some(read) => read?.rows.iter().map(EstimateRow::from).collect(),
        None => Vec::new(),
    };
    let foot_radius = robot.legs.iter().map(|l| l.foot_radius).fold(0.0, f64::max);
    let fall = FallCriteria { min_height: 0.5 * (config.body_height + foot_radius), max_tilt_deg: 30.0 };
    let mut f: RunFigures = run_figures(&truth, &estimate, config.startup, config.gait.ideal_speed(), fall);
    // Off flat ground, the fall is judged over the terrain under the body, not over z = 0.
    let radii = LegId::ALL.map(|id| robot.leg(id).foot_radius);
    let ground = ground_figures(&truth_rows, &config.world.terrain, radii, config.startup, fall);
    f.fell = ground.fell_at_s.is_some();
    let physics = stats::read::<PhysicsStats>(dir)?.unwrap_or_default();
    let estimator = stats::read::<EstimatorServiceStats>(dir)?.unwrap_or_default();
    let planner = stats::read::<PlannerServiceStats>(dir)?.unwrap_or_default();
    let controller_stats = stats::read::<ControllerServiceStats>(dir)?.unwrap_or_default();
    // A physics that wrote no stats (it failed) leaves the truth log's length.
    let sim_ticks = if physics.ticks > 0 { physics.ticks } else { truth.len() as u64 };
    let seq_gaps = physics.command_seq_gaps
        + estimator.sensors_seq_gaps
        + planner.estimate_seq_gaps
        + controller_stats.sensors_seq_gaps
        + controller_stats.setpoint_seq_gaps;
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
        "engine": config.physics.engine.name(),
        // Whether the engine's world stayed physical (`quadvtc_physics::momentum`): figures after a
        // divergence are not the robot's.
        "physics_health": physics.engine_health,
        "clock": clock.to_string(),
        "duration_s": duration,
        "sim_ticks": sim_ticks,
        "fell": f.fell,
        // The planner's own call, from the estimates (`quadvtc_shared::control::fall`): when, why,
        // and the ticks the controller damped the crouched robot after it.
        "fall": {
            "detected": planner.node.fall,
            "damped_ticks": controller_stats.node.fallen_damping_ticks,
        },
        "pitch_p2p_deg": f.pitch_p2p_deg,
        "roll_p2p_deg": f.roll_p2p_deg,
        "yaw_drift_deg": f.yaw_drift_deg,
        "pitch_max_abs_deg": f.pitch_max_abs_deg,
        "roll_max_abs_deg": f.roll_max_abs_deg,
        "travel_m": f.travel_m,
        "ideal_travel_m": f.ideal_travel_m,
        "swing_lift": swing_lift,
        // The share of joint-steps whose torque was at the effort limit, by role (the drives').
        "effort_saturation": {
            "side_swing": physics.drives.saturation_share()[0],
            "hip": physics.drives.saturation_share()[1],
            "knee": physics.drives.saturation_share()[2],
        },
        // The world beyond the robot and what it did there (`quadvtc_shared::run::ground_figures`).
        "world": {
            "terrain": config.world.terrain.kind(),
            "pushes_applied": physics.pushes_applied,
            "payload_kg": config.world.payload.mass,
            "mass_scale": config.physics.mass_scale,
            "effort_scale": config.physics.effort_scale,
            "ground": ground,
        },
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
            (Some(min), Some(max)) => {
                serde_json::json!({ "swings": shares.len(), "min": min, "median": percentile(&shares, 0.5), "max": max })
            }
            _ => serde_json::json!({ "swings": 0 }),
        };
        legs.insert(leg.name().to_string(), figures);
    }
    serde_json::json!({ "step_height_mm": config.gait.step_height * 1e3, "share_of_step_height": legs })
}
