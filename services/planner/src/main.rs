//! quadvtc-planner: Estimate and Command in, Setpoint out, around
//! [`PlannerNode`](quadvtc_shared::nodes::PlannerNode) (the start-up stand, the gait schedule,
//! quintic feet, posture control, IK; a stand again after an outage). This binary is the node's
//! adapter: ports, the wait loop, faults and the stats file.

use anyhow::{anyhow, Result};
use quadvtc_ipc::params::ParamPort;
use quadvtc_ipc::service::{self, log_events, memory, waitset_on, Service};
use quadvtc_ipc::{monotonic_ns, new_waitset, physics_running, Inbox, Outbox, TelemetryCounters, TelemetryReporter};
use quadvtc_shared::messages::{Command, Estimate, Setpoint, VelocityCommand};
use quadvtc_shared::nodes::PlannerNode;
use quadvtc_shared::options::Role;
use quadvtc_shared::stats::{PlannerServiceStats, ServiceRun};

fn main() {
    service::run(Role::Planner, "quadvtc's gait planner process (started by `quadvtc run`)", run);
}

fn run(mut s: Service) -> Result<()> {
    let mut planner = PlannerNode::new(&s.config, &s.robot, s.args.controller).with_script(s.args.script()?);
    planner.set_param_script(&s.args.param_script()?);

    let mut setpoint_out = Outbox::<Setpoint>::open(&s.node)?;
    if let Some(recorder) = s.args.recorder::<Setpoint>("planner")? {
        setpoint_out.record_into(recorder);
    }
    // The live velocity commands as they took effect: a replay applies them at the same ticks.
    let mut applied_record = s.args.recorder::<VelocityCommand>("planner")?;
    let mut telemetry = TelemetryReporter::open(&s.node, "planner", quadvtc_ipc::TELEMETRY_EVERY_TICKS)?;
    let mut params = ParamPort::open(&s.node, &mut planner, &s.args.run_dir, s.args.restarted)?;
    s.wait_for("the controller to subscribe to Setpoint", || setpoint_out.subscribed_by(&s.args.run_id, "controller"))?;
    let command_in = Inbox::<Command>::open(&s.node)?;
    // Read with every estimate: a velocity command takes effect at the next tick, and nothing
    // is woken for it.
    let velocity_in = Inbox::<VelocityCommand>::open_polled(&s.node)?;
    let estimate_in = Inbox::<Estimate>::open(&s.node)?;
    let waitset = new_waitset()?;
    let _guards = waitset_on(&waitset, &[estimate_in.listener()])?;

    let (mut estimates, mut commands, mut velocity) =
        (Vec::with_capacity(16), Vec::with_capacity(16), Vec::with_capacity(16));
    let mut faults = std::mem::take(&mut s.faults);
    // A restarted estimator leaves the Estimate topic without a publisher for a moment: the run
    // is over only when physics, its clock, is gone too.
    let upstream = || estimate_in.publishers() > 0 || physics_running(&s.args.run_id);
    let ended = s.serve(&waitset, upstream, || {
        estimates.clear();
        commands.clear();
        estimate_in.receive_all(&mut estimates)?;
        let took_ns = monotonic_ns();
        command_in.receive_all(&mut commands)?;
        commands.iter().for_each(|c| planner.command(c));
        velocity.clear();
        velocity_in.receive_all(&mut velocity)?;
        velocity.iter().for_each(|v| planner.velocity_command(v));
        for estimate in &estimates {
            let answer = planner.step(estimate).map_err(|e| anyhow!("the first plan is unreachable: {e}"));
            log_events(planner.drain_events());
            for applied in planner.drain_applied_commands() {
                if let Some(r) = &mut applied_record {
                    r.write(&applied).map_err(|e| anyhow!("{e}"))?;
                }
            }
            let Some(mut a) = answer? else { continue };
            a.sample.chain = estimate.chain;
            a.sample.chain.sent_ns[0] = estimate.header.send_time_ns;
            a.sample.chain.took_ns[1] = took_ns;
            if a.repeat {
                setpoint_out.send(a.sample, a.tick, a.sim_time)?;
                continue;
            }
            setpoint_out.send_unless_dropped(a.sample, a.tick, a.sim_time, &mut faults)?;
            let counters = TelemetryCounters {
                received: estimate_in.received(),
                seq_gaps: estimate_in.seq_gaps(),
                ..Default::default()
            };
            telemetry.tick(a.tick, a.sim_time, a.compute_ns, counters)?;
        }
        params.tend(&mut planner)?;
        Ok(!estimates.is_empty())
    })?;
    setpoint_out.finish_recording()?;
    if let Some(r) = &mut applied_record {
        r.finish().map_err(|e| anyhow!("{e}"))?;
    }
    s.write_stats(&PlannerServiceStats {
        run: ServiceRun {
            in_process: false,
            ended: format!("{ended:?}"),
            faults_applied: faults.applied,
            mean_compute_us: telemetry.mean_compute_us(),
        },
        estimates_received: estimate_in.received(),
        estimate_seq_gaps: estimate_in.seq_gaps(),
        node: *planner.stats(),
        memory: memory(),
    })
}
