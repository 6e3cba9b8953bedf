//! quadvtc-controller: Sensors and Setpoint in, Command out, around
//! [`ControllerNode`](quadvtc_shared::nodes::ControllerNode): one Command answering each Sensors
//! sample, by the VTC law (eq. 32–34) or the safe damping torque. This binary is the node's
//! adapter: ports, the wait loop, faults and the stats file.

use anyhow::Result;
use quadvtc_ipc::params::ParamPort;
use quadvtc_ipc::service::{self, log_events, memory, waitset_on, Service};
use quadvtc_ipc::{monotonic_ns, new_waitset, Handled, Inbox, Outbox, TelemetryCounters, TelemetryReporter};
use quadvtc_shared::messages::{Command, Sensors, Setpoint};
use quadvtc_shared::nodes::ControllerNode;
use quadvtc_shared::options::Role;
use quadvtc_shared::stats::{ControllerServiceStats, ServiceRun};
use std::time::{Duration, Instant};

fn main() {
    service::run(Role::Controller, "quadvtc's VTC controller process (started by `quadvtc run`)", run);
}

fn run(mut s: Service) -> Result<()> {
    let mut controller = ControllerNode::new(&s.config, &s.robot, s.args.controller, s.args.clock);
    controller.set_param_script(&s.args.param_script()?);

    let mut command_out = Outbox::<Command>::open(&s.node)?;
    if let Some(recorder) = s.args.recorder::<Command>("controller")? {
        command_out.record_into(recorder);
    }
    let mut telemetry = TelemetryReporter::open(&s.node, "controller", quadvtc_ipc::TELEMETRY_EVERY_TICKS)?;
    let mut params = ParamPort::open(&s.node, &mut controller, &s.args.run_dir, s.args.restarted)?;
    s.wait_for("physics to subscribe to Command", || command_out.subscribed_by(&s.args.run_id, "physics"))?;
    let setpoint_in = Inbox::<Setpoint>::open(&s.node)?;
    // Sensors are read when a set-point wakes the controller, or by the node's deadline: a
    // wake-up on Sensors too would come before the estimator's and cost each tick a switch.
    let sensors_in = Inbox::<Sensors>::open_polled(&s.node)?;
    let waitset = new_waitset()?;
    let _guards = waitset_on(&waitset, &[setpoint_in.listener()])?;

    let (mut sensors, mut setpoints, mut answers) =
        (Vec::with_capacity(16), Vec::with_capacity(16), Vec::with_capacity(16));
    let mut faults = std::mem::take(&mut s.faults);
    let ended = s.serve(
        &waitset,
        || sensors_in.publishers() > 0,
        || {
            sensors.clear();
            setpoints.clear();
            answers.clear();
            sensors_in.receive_all(&mut sensors)?;
            setpoint_in.receive_all(&mut setpoints)?;
            sensors.iter().for_each(|x| controller.sensors(*x));
            setpoints.iter().for_each(|p| controller.setpoint(*p));
            // A Sensors sample waiting for its set-point asks to be woken by a deadline, to the µs.
            let wake_by_ns = controller.step(monotonic_ns(), &mut answers, &mut |t, p| {
                if faults.nan_now(t) {
                    p.q_desired[0] = f64::NAN;
                }
            });
            log_events(controller.drain_events());
            for a in &answers {
                if a.repeat {
                    command_out.send(a.sample, a.tick, a.sim_time)?;
                    continue;
                }
                if let Some(delay) = faults.delay_now(a.sim_time) {
                    std::thread::sleep(delay);
                }
                command_out.send_unless_dropped(a.sample, a.tick, a.sim_time, &mut faults)?;
                let stats = controller.stats();
                let (received, seq_gaps) =
                    (sensors_in.received() + setpoint_in.received(), sensors_in.seq_gaps() + setpoint_in.seq_gaps());
                let counters = TelemetryCounters {
                    received,
                    late: stats.stale_setpoints,
                    seq_gaps,
                    safe: stats.safe_ticks,
                    ..Default::default()
                };
                telemetry.tick(a.tick, a.sim_time, a.compute_ns, counters)?;
            }
            params.tend(&mut controller)?;
            let wake_by = wake_by_ns.map(|at| Instant::now() + Duration::from_nanos(at.saturating_sub(monotonic_ns())));
            Ok(Handled { progressed: !sensors.is_empty() || !setpoints.is_empty() || !answers.is_empty(), wake_by })
        },
    )?;
    command_out.finish_recording()?;
    s.write_stats(&ControllerServiceStats {
        run: ServiceRun {
            in_process: false,
            ended: format!("{ended:?}"),
            faults_applied: faults.applied,
            mean_compute_us: telemetry.mean_compute_us(),
        },
        sensors_received: sensors_in.received(),
        sensors_seq_gaps: sensors_in.seq_gaps(),
        setpoints_received: setpoint_in.received(),
        setpoint_seq_gaps: setpoint_in.seq_gaps(),
        node: *controller.stats(),
        memory: memory(),
    })
}
