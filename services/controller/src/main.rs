//! quadvtc-controller: Sensors and Setpoint in, Command out, around
//! [`ControllerNode`](quadvtc_shared::nodes::ControllerNode) (one Command answering each Sensors
//! sample, by the VTC law, eq. 32–34, or the safe damping torque). This binary is its adapter:
//! iceoryx2 ports, the wait loop, faults, log lines and the stats file.

use anyhow::{anyhow, Result};
use clap::Parser;
use quadvtc_ipc::{monotonic_ns, new_waitset, open_node, serve, wait_until, write_node_stats, ControllerKind, Handled, Inbox, Outbox, ServiceArgs, TelemetryCounters, TelemetryReporter};
use quadvtc_shared::config::Config;
use quadvtc_shared::messages::{Command, Sensors, Setpoint};
use quadvtc_shared::nodes::ControllerNode;
use quadvtc_shared::robot::RobotModel;
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(name = "quadvtc-controller", about = "quadvtc's VTC controller process (started by `quadvtc run`)")]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
}

fn main() {
    if let Err(e) = run(Args::parse().service) {
        eprintln!("quadvtc-controller: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: ServiceArgs) -> Result<()> {
    let config = Config::load(&args.config)?;
    let robot = RobotModel::from_urdf_file(&config.urdf)?;
    let gains = match args.controller {
        ControllerKind::Vtc => config.vtc,
        ControllerKind::Olc => config.olc,
    };
    let mut controller = ControllerNode::new(&config, &robot, gains, args.clock);
    let mut faults = args.faults_for("controller")?;

    let node = open_node(&args.run_id, "controller")?;
    let mut command_out = Outbox::<Command>::open(&node)?;
    let mut telemetry = TelemetryReporter::open(&node, "controller", 100)?;
    let peer_timeout = Duration::from_secs_f64(args.peer_timeout);
    wait_until(&args.run_id, "physics to subscribe to Command", peer_timeout, || command_out.subscribers() >= 1)?;
    let setpoint_in = Inbox::<Setpoint>::open(&node)?;
    let sensors_in = Inbox::<Sensors>::open(&node)?;
    let waitset = new_waitset()?;
    let _g1 = waitset.attach_notification(sensors_in.listener()).map_err(|e| anyhow!("waitset: {e:?}"))?;
    let _g2 = waitset.attach_notification(setpoint_in.listener()).map_err(|e| anyhow!("waitset: {e:?}"))?;

    // How often a silent loop looks for a dead peer; a Sensors sample waiting for its set-point
    // asks for its own wake-up, to the µs.
    let poll = Duration::from_millis(100);
    let (mut sensors_buf, mut setpoint_buf, mut answers) = (Vec::with_capacity(16), Vec::with_capacity(16), Vec::with_capacity(16));
    let ended = serve(&args.run_id, &waitset, poll, peer_timeout, || sensors_in.publishers() > 0, || {
        sensors_buf.clear();
        setpoint_buf.clear();
        sensors_in.receive_all(&mut sensors_buf)?;
        setpoint_in.receive_all(&mut setpoint_buf)?;
        sensors_buf.iter().for_each(|s| controller.sensors(*s));
        setpoint_buf.iter().for_each(|p| controller.setpoint(*p));
        answers.clear();
        let wake_by_ns = controller.step(monotonic_ns(), &mut answers, &mut |t, p| {
            if faults.nan_now(t) {
                p.q_desired[0] = f64::NAN;
            }
        });
        for event in controller.drain_events() {
            eprintln!("quadvtc-controller: {event}");
        }
        for a in &answers {
            if a.repeat {
                command_out.send(a.command, a.tick, a.sim_time)?;
                continue;
            }
            if let Some(delay) = faults.delay_now(a.sim_time) {
                std::thread::sleep(delay);
            }
            command_out.send_unless_dropped(a.command, a.tick, a.sim_time, &mut faults)?;
            let stats = controller.stats();
            let counters = TelemetryCounters {
                received: sensors_in.received() + setpoint_in.received(),
                late: stats.stale_setpoints,
                seq_gaps: sensors_in.seq_gaps() + setpoint_in.seq_gaps(),
                safe: stats.safe_ticks,
                ..Default::default()
            };
            telemetry.tick(a.tick, a.sim_time, a.compute_ns, counters)?;
        }
        let wake_by = wake_by_ns.map(|at| Instant::now() + Duration::from_nanos(at.saturating_sub(monotonic_ns())));
        Ok(Handled { progressed: !sensors_buf.is_empty() || !setpoint_buf.is_empty() || !answers.is_empty(), wake_by })
    })?;
    let ports = serde_json::json!({
        "service": "controller",
        "ended": format!("{ended:?}"),
        "sensors_received": sensors_in.received(),
        "sensors_seq_gaps": sensors_in.seq_gaps(),
        "setpoints_received": setpoint_in.received(),
        "setpoint_seq_gaps": setpoint_in.seq_gaps(),
        "faults_applied": faults.applied,
        "mean_compute_us": telemetry.mean_compute_us(),
    });
    write_node_stats(&args.run_dir, "controller.stats.json", ports, controller.stats())
}
