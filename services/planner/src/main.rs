//! quadvtc-planner: Estimate in, Setpoint out, every tick: trot schedule, quintic feet,
//! posture control on the estimated attitude, IK. It also reads the controller's Command modes:
//! after safe mode (or a silent estimator or controller) the gait starts again from a stand.

use anyhow::{anyhow, Result};
use clap::Parser;
use quadvtc_ipc::{monotonic_ns, physics_running, new_waitset, open_node, serve, wait_until, write_stats, Inbox, LastAnswer, Outbox, Seen, ServiceArgs, TelemetryCounters, TelemetryReporter};
use quadvtc_shared::config::Config;
use quadvtc_shared::messages::{Command, Estimate, Setpoint};
use quadvtc_shared::planner::Planner;
use quadvtc_shared::posture::NominalStance;
use quadvtc_shared::recovery::{GaitAction, GaitSupervisor};
use quadvtc_shared::robot::RobotModel;
use quadvtc_shared::trajectory::TrotSchedule;
use std::time::Duration;

#[derive(Parser)]
#[command(name = "quadvtc-planner", about = "quadvtc's gait planner process (started by `quadvtc run`)")]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
}

fn main() {
    if let Err(e) = run(Args::parse().service) {
        eprintln!("quadvtc-planner: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: ServiceArgs) -> Result<()> {
    let config = Config::load(&args.config)?;
    let robot = RobotModel::from_urdf_file(&config.urdf)?;
    let dt = 1.0 / config.control_rate;
    let stance = NominalStance::below_hips(&robot, config.body_height);
    let mut planner = Planner::new(args.controller.mode(), TrotSchedule { gait: config.gait }, stance, config.startup, config.posture);

    let node = open_node(&args.run_id, "planner")?;
    let mut setpoint_out = Outbox::<Setpoint>::open(&node)?;
    let mut telemetry = TelemetryReporter::open(&node, "planner", 100)?;
    let peer_timeout = Duration::from_secs_f64(args.peer_timeout);
    wait_until(&args.run_id, "the controller to subscribe to Setpoint", peer_timeout, || setpoint_out.subscribers() >= 1)?;
    let command_in = Inbox::<Command>::open(&node)?;
    let estimate_in = Inbox::<Estimate>::open(&node)?;
    let waitset = new_waitset()?;
    let _guard = waitset.attach_notification(estimate_in.listener()).map_err(|e| anyhow!("waitset: {e:?}"))?;

    let mut samples = Vec::with_capacity(16);
    let mut commands = Vec::with_capacity(16);
    let mut supervisor = GaitSupervisor::new();
    let mut faults = args.faults_for("planner")?;
    let (mut ik_failures, mut invalid, mut repeats) = (0u64, 0u64, 0u64);
    let mut last_answer = LastAnswer::<Setpoint>::default();
    let ended = serve(&args.run_id, &waitset, Duration::from_millis(100), peer_timeout, || estimate_in.publishers() > 0 || physics_running(&args.run_id), || {
        samples.clear();
        commands.clear();
        estimate_in.receive_all(&mut samples)?;
        command_in.receive_all(&mut commands)?;
        for c in &commands {
            supervisor.command(c.header.seq, c.header.tick, c.mode);
        }
        for e in &samples {
            match last_answer.check(e.header.tick) {
                Seen::Repeat(answer) => {
                    repeats += 1;
                    setpoint_out.send(answer, e.header.tick, e.header.sim_time)?;
                    continue;
                }
                Seen::Old => continue,
                Seen::New => {}
            }
            let state = match e.to_state() {
                Ok(s) => s,
                Err(err) => {
                    invalid += 1;
                    if invalid <= 3 {
                        eprintln!("quadvtc-planner: {err}");
                    }
                    continue;
                }
            };
            let start = monotonic_ns();
            if planner.gait_origin().is_none() && e.header.tick > 0 {
                eprintln!("quadvtc-planner: joined the run at tick {}: the gait starts from a stand", e.header.tick);
            }
            let was_holding = supervisor.holding();
            if supervisor.estimate(e.header.seq, e.header.tick, e.drives_damping_ticks) == GaitAction::HoldStand {
                if !was_holding {
                    eprintln!("quadvtc-planner: tick {}: the stack is not tracking; holding the stand", e.header.tick);
                }
                planner.restart_from_stand(e.header.sim_time);
            } else if was_holding {
                eprintln!("quadvtc-planner: tick {}: tracking again; the gait starts from a stand", e.header.tick);
            }
            // A target the posture made unreachable keeps the previous plan (counted).
            let plan = match planner.step(&robot, e.header.sim_time, &state, dt) {
                Ok(plan) => plan,
                Err(err) => {
                    ik_failures += 1;
                    if ik_failures <= 3 {
                        eprintln!("quadvtc-planner: tick {}: {err}", e.header.tick);
                    }
                    match planner.last_plan() {
                        Some(p) => *p,
                        None => return Err(anyhow!("the first plan is unreachable: {err}")),
                    }
                }
            };
            let setpoint = Setpoint::from_plan(Default::default(), &plan);
            setpoint_out.send_unless_dropped(setpoint, e.header.tick, e.header.sim_time, &mut faults)?;
            last_answer.record(e.header.tick, setpoint);
            let counters = TelemetryCounters { received: estimate_in.received(), seq_gaps: estimate_in.seq_gaps(), ..Default::default() };
            telemetry.tick(e.header.tick, e.header.sim_time, monotonic_ns() - start, counters)?;
        }
        Ok(!samples.is_empty())
    })?;
    write_stats(
        &args.run_dir,
        "planner.stats.json",
        serde_json::json!({
            "service": "planner",
            "ended": format!("{ended:?}"),
            "estimates_received": estimate_in.received(),
            "estimate_seq_gaps": estimate_in.seq_gaps(),
            "invalid_samples": invalid,
            "ik_failures": ik_failures,
            "repeated_inputs": repeats,
            "gait_restarts": supervisor.restarts,
            "faults_applied": faults.applied,
            "mean_compute_us": telemetry.mean_compute_us(),
        }),
    )?;
    Ok(())
}
