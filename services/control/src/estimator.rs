//! The estimator's port: Sensors in, Estimate out (and a row of `estimate.csv`), around
//! [`EstimatorNode`] (it never reads Truth).

use anyhow::Result;
use iceoryx2::node::Node;
use quadvtc_ipc::faults::Faults;
use quadvtc_ipc::params::ParamPort;
use quadvtc_ipc::service::{memory, Service};
use quadvtc_ipc::{Ended, Ipc, Outbox, TelemetryCounters, TelemetryReporter};
use quadvtc_shared::data::background::Background;
use quadvtc_shared::data::logs::{open_estimate_log, EstimateRecord};
use quadvtc_shared::data::messages::{Estimate, Sensors};
use quadvtc_shared::data::stats::{EstimatorServiceStats, ServiceRun};
use quadvtc_shared::nodes::EstimatorNode;
use quadvtc_shared::run::options::Role;

/// See the module documentation.
pub struct EstimatorPort {
    pub node: EstimatorNode,
    log: Background<EstimateRecord>,
    pub estimate_out: Outbox<Estimate>,
    telemetry: TelemetryReporter,
    params: ParamPort,
    faults: Faults,
    span: tracing::Span,
    /// Sensors samples handed to the node.
    received: u64,
}

impl EstimatorPort {
    pub fn open(s: &Service, ipc: &Node<Ipc>) -> Result<Self> {
        let mut node = EstimatorNode::new(&s.config, &s.robot);
        node.set_param_script(&s.args.param_script()?);
        let log = open_estimate_log(&s.args.run_dir.join("estimate.csv"), s.args.restarted)?;
        let mut estimate_out = Outbox::<Estimate>::open(ipc)?;
        if let Some(recorder) = s.args.recorder::<Estimate>("estimator")? {
            estimate_out.record_into(recorder);
        }
        let telemetry = TelemetryReporter::open(ipc, "estimator", quadvtc_ipc::TELEMETRY_EVERY_TICKS)?;
        let params = ParamPort::open(ipc, &mut node, &s.args.run_dir, s.args.restarted)?;
        let faults = s.args.faults_for(Role::Estimator.name())?;
        let span = quadvtc_ipc::service::span_of(Role::Estimator, false);
        Ok(EstimatorPort { node, log, estimate_out, telemetry, params, faults, span, received: 0 })
    }

    /// The Estimate answering `sensors` (taken at `took_ns`), sent; returned as sent, for a
    /// planner in this process (`None`: no answer, or lost to a drop fault). `seq_gaps`: the
    /// Sensors inbox's count, if it has one.
    pub fn step(&mut self, sensors: &Sensors, took_ns: u64, seq_gaps: u64) -> Result<Option<Estimate>> {
        self.received += 1;
        let answer = self.node.step(sensors);
        crate::log_in(&self.span, self.node.drain_events());
        let Some(mut a) = answer else { return Ok(None) };
        a.sample.chain.took_ns[0] = took_ns;
        if a.repeat {
            return self.estimate_out.send(a.sample, a.tick, a.sim_time).map(Some);
        }
        let sent = self.estimate_out.send_unless_dropped(a.sample, a.tick, a.sim_time, &mut self.faults)?;
        let counters = TelemetryCounters { received: self.received, seq_gaps, ..Default::default() };
        self.telemetry.tick(a.tick, a.sim_time, a.compute_ns, counters)?;
        self.log.push(a.record())?;
        Ok(sent)
    }

    /// At each wake-up: the live parameters' requests and changes.
    pub fn tend(&mut self) -> Result<()> {
        self.params.tend(&mut self.node)
    }

    /// The end of the run: the log and the recording written out, the stats file.
    pub fn finish(mut self, s: &Service, ended: Ended, seq_gaps: u64) -> Result<()> {
        self.log.finish()?;
        self.estimate_out.finish_recording()?;
        s.write_stats(&EstimatorServiceStats {
            run: ServiceRun {
                in_process: false,
                ended: format!("{ended:?}"),
                faults_applied: self.faults.applied,
                mean_compute_us: self.telemetry.mean_compute_us(),
            },
            sensors_received: self.received,
            sensors_seq_gaps: seq_gaps,
            node: *self.node.stats(),
            memory: memory(),
        })
    }
}
