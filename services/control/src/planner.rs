//! The planner's port: Estimate, Command and live velocity commands in, Setpoint out, around
//! [`PlannerNode`] (the start-up stand, the gait schedule, quintic feet, posture control, IK; a
//! stand again after an outage).

use anyhow::{anyhow, Result};
use iceoryx2::node::Node;
use quadvtc_ipc::faults::Faults;
use quadvtc_ipc::params::ParamPort;
use quadvtc_ipc::service::{memory, Service};
use quadvtc_ipc::{Ended, Ipc, Outbox, TelemetryCounters, TelemetryReporter};
use quadvtc_shared::data::messages::{Command, Estimate, Setpoint, VelocityCommand};
use quadvtc_shared::data::record::Recorder;
use quadvtc_shared::data::stats::{PlannerServiceStats, ServiceRun};
use quadvtc_shared::nodes::PlannerNode;
use quadvtc_shared::run::options::Role;

/// See the module documentation.
pub struct PlannerPort {
    pub node: PlannerNode,
    pub setpoint_out: Outbox<Setpoint>,
    /// The live velocity commands as they took effect: a replay applies them at the same ticks.
    applied_record: Option<Recorder<VelocityCommand>>,
    telemetry: TelemetryReporter,
    params: ParamPort,
    faults: Faults,
    span: tracing::Span,
    /// Estimates handed to the node.
    received: u64,
}

impl PlannerPort {
    pub fn open(s: &Service, ipc: &Node<Ipc>) -> Result<Self> {
        let mut node = PlannerNode::new(&s.config, &s.robot, s.args.controller).with_script(s.args.script()?);
        node.set_param_script(&s.args.param_script()?);
        let mut setpoint_out = Outbox::<Setpoint>::open(ipc)?;
        if let Some(recorder) = s.args.recorder::<Setpoint>("planner")? {
            setpoint_out.record_into(recorder);
        }
        let applied_record = s.args.recorder::<VelocityCommand>("planner")?;
        let telemetry = TelemetryReporter::open(ipc, "planner", quadvtc_ipc::TELEMETRY_EVERY_TICKS)?;
        let params = ParamPort::open(ipc, &mut node, &s.args.run_dir, s.args.restarted)?;
        let faults = s.args.faults_for(Role::Planner.name())?;
        let span = quadvtc_ipc::service::span_of(Role::Planner, false);
        Ok(PlannerPort { node, setpoint_out, applied_record, telemetry, params, faults, span, received: 0 })
    }

    /// Commands and velocity commands, seen before the next estimate.
    pub fn inputs(&mut self, commands: &[Command], velocity: &[VelocityCommand]) {
        commands.iter().for_each(|c| self.node.command(c));
        velocity.iter().for_each(|v| self.node.velocity_command(v));
    }

    /// The Setpoint answering `estimate` (taken at `took_ns`), sent; returned as sent, for a
    /// controller in this process (`None`: no answer, or lost to a drop fault).
    pub fn step(&mut self, estimate: &Estimate, took_ns: u64, seq_gaps: u64) -> Result<Option<Setpoint>> {
        self.received += 1;
        let answer = self.node.step(estimate).map_err(|e| anyhow!("the first plan is unreachable: {e}"));
        crate::log_in(&self.span, self.node.drain_events());
        for applied in self.node.drain_applied_commands() {
            if let Some(r) = &mut self.applied_record {
                r.write(&applied).map_err(|e| anyhow!("{e}"))?;
            }
        }
        let Some(mut a) = answer? else { return Ok(None) };
        a.sample.chain = estimate.chain;
        a.sample.chain.sent_ns[0] = estimate.header.send_time_ns;
        a.sample.chain.took_ns[1] = took_ns;
        if a.repeat {
            return self.setpoint_out.send(a.sample, a.tick, a.sim_time).map(Some);
        }
        let sent = self.setpoint_out.send_unless_dropped(a.sample, a.tick, a.sim_time, &mut self.faults)?;
        let counters = TelemetryCounters { received: self.received, seq_gaps, ..Default::default() };
        self.telemetry.tick(a.tick, a.sim_time, a.compute_ns, counters)?;
        Ok(sent)
    }

    /// At each wake-up: the live parameters' requests and changes.
    pub fn tend(&mut self) -> Result<()> {
        self.params.tend(&mut self.node)
    }

    /// The end of the run: the recordings written out, the stats file.
    pub fn finish(mut self, s: &Service, ended: Ended, seq_gaps: u64) -> Result<()> {
        self.setpoint_out.finish_recording()?;
        if let Some(r) = &mut self.applied_record {
            r.finish().map_err(|e| anyhow!("{e}"))?;
        }
        s.write_stats(&PlannerServiceStats {
            run: ServiceRun {
                in_process: false,
                ended: format!("{ended:?}"),
                faults_applied: self.faults.applied,
                mean_compute_us: self.telemetry.mean_compute_us(),
            },
            estimates_received: self.received,
            estimate_seq_gaps: seq_gaps,
            node: *self.node.stats(),
            memory: memory(),
        })
    }
}
