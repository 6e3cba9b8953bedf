//! quadvtc-estimator: Sensors in, Estimate out, every tick, around
//! [`EstimatorNode`](quadvtc_shared::nodes::EstimatorNode) (it never reads Truth). This binary is
//! the node's adapter: ports, the wait loop, faults, `estimate.csv` and the stats file.

use anyhow::Result;
use quadvtc_ipc::params::ParamPort;
use quadvtc_ipc::service::{self, log_events, memory, waitset_on, Service};
use quadvtc_ipc::{monotonic_ns, new_waitset, Inbox, Outbox, TelemetryCounters, TelemetryReporter};
use quadvtc_shared::logs::open_estimate_log;
use quadvtc_shared::messages::{Estimate, Sensors};
use quadvtc_shared::nodes::EstimatorNode;
use quadvtc_shared::options::Role;
use quadvtc_shared::stats::{EstimatorServiceStats, ServiceRun};

fn main() {
    service::run(Role::Estimator, "quadvtc's state estimator process (started by `quadvtc run`)", run);
}

fn run(mut s: Service) -> Result<()> {
    let mut estimator = EstimatorNode::new(&s.config, &s.robot);
    estimator.set_param_script(&s.args.param_script()?);
    let mut log = open_estimate_log(&s.args.run_dir.join("estimate.csv"), s.args.restarted)?;

    let mut estimate_out = Outbox::<Estimate>::open(&s.node)?;
    if let Some(recorder) = s.args.recorder::<Estimate>("estimator")? {
        estimate_out.record_into(recorder);
    }
    let mut telemetry = TelemetryReporter::open(&s.node, "estimator", quadvtc_ipc::TELEMETRY_EVERY_TICKS)?;
    let mut params = ParamPort::open(&s.node, &mut estimator, &s.args.run_dir, s.args.restarted)?;
    s.wait_for("the planner to subscribe to Estimate", || estimate_out.subscribed_by(&s.args.run_id, "planner"))?;
    let sensors_in = Inbox::<Sensors>::open(&s.node)?;
    let waitset = new_waitset()?;
    let _guards = waitset_on(&waitset, &[sensors_in.listener()])?;

    let mut samples = Vec::with_capacity(16);
    let mut faults = std::mem::take(&mut s.faults);
    let ended = s.serve(
        &waitset,
        || sensors_in.publishers() > 0,
        || {
            samples.clear();
            sensors_in.receive_all(&mut samples)?;
            let took_ns = monotonic_ns();
            for sensors in &samples {
                let answer = estimator.step(sensors);
                log_events(estimator.drain_events());
                let Some(mut a) = answer else { continue };
                a.sample.chain.took_ns[0] = took_ns;
                if a.repeat {
                    estimate_out.send(a.sample, a.tick, a.sim_time)?;
                    continue;
                }
                estimate_out.send_unless_dropped(a.sample, a.tick, a.sim_time, &mut faults)?;
                let counters = TelemetryCounters {
                    received: sensors_in.received(),
                    seq_gaps: sensors_in.seq_gaps(),
                    ..Default::default()
                };
                telemetry.tick(a.tick, a.sim_time, a.compute_ns, counters)?;
                log.push(a.record())?;
            }
            params.tend(&mut estimator)?;
            Ok(!samples.is_empty())
        },
    )?;
    log.finish()?;
    estimate_out.finish_recording()?;
    s.write_stats(&EstimatorServiceStats {
        run: ServiceRun {
            in_process: false,
            ended: format!("{ended:?}"),
            faults_applied: faults.applied,
            mean_compute_us: telemetry.mean_compute_us(),
        },
        sensors_received: sensors_in.received(),
        sensors_seq_gaps: sensors_in.seq_gaps(),
        node: *estimator.stats(),
        memory: memory(),
    })
}
