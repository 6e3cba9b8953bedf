//! quadvtc-planner: Estimate in, Setpoint out, every tick, around
//! [`PlannerNode`](quadvtc_shared::nodes::PlannerNode) (trot schedule, quintic feet, posture
//! control on the estimated attitude, IK; after an outage the gait starts again from a stand). It
//! also reads the controller's Commands. This binary is its adapter: iceoryx2 ports, the wait
//! loop, faults, log lines and the stats file.

use anyhow::{anyhow, Result};
use clap::Parser;
use quadvtc_ipc::{physics_running, new_waitset, open_node, serve, wait_until, write_node_stats, Inbox, Outbox, ServiceArgs, TelemetryCounters, TelemetryReporter};
use quadvtc_shared::config::Config;
use quadvtc_shared::messages::{Command, Estimate, Setpoint};
use quadvtc_shared::nodes::PlannerNode;
use quadvtc_shared::robot::RobotModel;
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
    let mut planner = PlannerNode::new(&config, &robot, args.controller.mode());
    let mut faults = args.faults_for("planner")?;

    let node = open_node(&args.run_id, "planner")?;
    let mut setpoint_out = Outbox::<Setpoint>::open(&node)?;
    let mut telemetry = TelemetryReporter::open(&node, "planner", 100)?;
    let peer_timeout = Duration::from_secs_f64(args.peer_timeout);
    wait_until(&args.run_id, "the controller to subscribe to Setpoint", peer_timeout, || setpoint_out.subscribers() >= 1)?;
    let command_in = Inbox::<Command>::open(&node)?;
    let estimate_in = Inbox::<Estimate>::open(&node)?;
    let waitset = new_waitset()?;
    let _guard = waitset.attach_notification(estimate_in.listener()).map_err(|e| anyhow!("waitset: {e:?}"))?;

    let (mut samples, mut commands) = (Vec::with_capacity(16), Vec::with_capacity(16));
    let upstream = || estimate_in.publishers() > 0 || physics_running(&args.run_id);
    let ended = serve(&args.run_id, &waitset, Duration::from_millis(100), peer_timeout, upstream, || {
        samples.clear();
        commands.clear();
        estimate_in.receive_all(&mut samples)?;
        command_in.receive_all(&mut commands)?;
        commands.iter().for_each(|c| planner.command(c));
        for e in &samples {
            let answer = planner.step(e).map_err(|err| anyhow!("the first plan is unreachable: {err}"));
            for event in planner.drain_events() {
                eprintln!("quadvtc-planner: {event}");
            }
            let Some(a) = answer? else { continue };
            if a.repeat {
                setpoint_out.send(a.setpoint, a.tick, a.sim_time)?;
                continue;
            }
            setpoint_out.send_unless_dropped(a.setpoint, a.tick, a.sim_time, &mut faults)?;
            let counters = TelemetryCounters { received: estimate_in.received(), seq_gaps: estimate_in.seq_gaps(), ..Default::default() };
            telemetry.tick(a.tick, a.sim_time, a.compute_ns, counters)?;
        }
        Ok(!samples.is_empty())
    })?;
    let ports = serde_json::json!({
        "service": "planner",
        "ended": format!("{ended:?}"),
        "estimates_received": estimate_in.received(),
        "estimate_seq_gaps": estimate_in.seq_gaps(),
        "faults_applied": faults.applied,
        "mean_compute_us": telemetry.mean_compute_us(),
    });
    write_node_stats(&args.run_dir, "planner.stats.json", ports, planner.stats())
}
