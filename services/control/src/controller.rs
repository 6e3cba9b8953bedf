//! The controller's port: Sensors and Setpoint in, Command out, around [`ControllerNode`]: one
//! Command answering each Sensors sample, by the control law or the safe damping torque.

use anyhow::Result;
use iceoryx2::node::Node;
use quadvtc_ipc::faults::Faults;
use quadvtc_ipc::params::ParamPort;
use quadvtc_ipc::service::{memory, Service};
use quadvtc_ipc::{monotonic_ns, Ended, Ipc, Outbox, TelemetryCounters, TelemetryReporter};
use quadvtc_shared::data::messages::{Command, Sensors, Setpoint};
use quadvtc_shared::data::stats::{ControllerServiceStats, ServiceRun};
use quadvtc_shared::nodes::{ControllerAnswer, ControllerNode};
use quadvtc_shared::run::options::Role;

/// See the module documentation.
pub struct ControllerPort {
    pub node: ControllerNode,
    pub command_out: Outbox<Command>,
    telemetry: TelemetryReporter,
    params: ParamPort,
    faults: Faults,
    span: tracing::Span,
    /// The node's answers of one wake-up (kept: no allocation per tick).
    answers: Vec<ControllerAnswer>,
    /// Sensors samples and set-points handed to the node.
    sensors_received: u64,
    setpoints_received: u64,
}

/// The inbox counters of the controller's inputs that come from other processes.
#[derive(Debug, Clone, Copy, Default)]
pub struct SeqGaps {
    pub sensors: u64,
    pub setpoints: u64,
}

impl ControllerPort {
    pub fn open(s: &Service, ipc: &Node<Ipc>) -> Result<Self> {
        let mut node = ControllerNode::new(&s.config, &s.robot, s.args.controller, s.args.clock);
        node.set_param_script(&s.args.param_script()?);
        let mut command_out = Outbox::<Command>::open(ipc)?;
        if let Some(recorder) = s.args.recorder::<Command>("controller")? {
            command_out.record_into(recorder);
        }
        let telemetry = TelemetryReporter::open(ipc, "controller", quadvtc_ipc::TELEMETRY_EVERY_TICKS)?;
        let params = ParamPort::open(ipc, &mut node, &s.args.run_dir, s.args.restarted)?;
        let faults = s.args.faults_for(Role::Controller.name())?;
        let span = quadvtc_ipc::service::span_of(Role::Controller, false);
        Ok(ControllerPort {
            node,
            command_out,
            telemetry,
            params,
            faults,
            span,
            answers: Vec::with_capacity(16),
            sensors_received: 0,
            setpoints_received: 0,
        })
    }

    /// Hand the node what arrived, step it, and send each Command it answered (and append it to
    /// `sent`, for a planner in this process). Returns, in real time, when a Sensors sample
    /// still waiting for its set-point stops waiting (ns): step again then at the latest.
    pub fn step(
        &mut self,
        sensors: &[Sensors],
        setpoints: &[Setpoint],
        gaps: SeqGaps,
        sent: &mut Vec<Command>,
    ) -> Result<Option<u64>> {
        self.sensors_received += sensors.len() as u64;
        self.setpoints_received += setpoints.len() as u64;
        sensors.iter().for_each(|x| self.node.sensors(*x));
        setpoints.iter().for_each(|p| self.node.setpoint(*p));
        self.answers.clear();
        let faults = &mut self.faults;
        let wake_by_ns = self.node.step(monotonic_ns(), &mut self.answers, &mut |t, p| {
            if faults.nan_now(t) {
                p.q_desired[0] = f64::NAN;
            }
        });
        crate::log_in(&self.span, self.node.drain_events());
        for a in &self.answers {
            if a.repeat {
                sent.push(self.command_out.send(a.sample, a.tick, a.sim_time)?);
                continue;
            }
            if let Some(delay) = self.faults.delay_now(a.sim_time) {
                std::thread::sleep(delay);
            }
            if let Some(c) = self.command_out.send_unless_dropped(a.sample, a.tick, a.sim_time, &mut self.faults)? {
                sent.push(c);
            }
            let stats = self.node.stats();
            let counters = TelemetryCounters {
                received: self.sensors_received + self.setpoints_received,
                late: stats.stale_setpoints,
                seq_gaps: gaps.sensors + gaps.setpoints,
                safe: stats.safe_ticks,
                ..Default::default()
            };
            self.telemetry.tick(a.tick, a.sim_time, a.compute_ns, counters)?;
        }
        Ok(wake_by_ns)
    }

    /// Whether this wake-up's step answered anything.
    pub fn answered(&self) -> bool {
        !self.answers.is_empty()
    }

    /// At each wake-up: the live parameters' requests and changes.
    pub fn tend(&mut self) -> Result<()> {
        self.params.tend(&mut self.node)
    }

    /// The end of the run: the recording written out, the stats file.
    pub fn finish(mut self, s: &Service, ended: Ended, gaps: SeqGaps) -> Result<()> {
        self.command_out.finish_recording()?;
        s.write_stats(&ControllerServiceStats {
            run: ServiceRun {
                in_process: false,
                ended: format!("{ended:?}"),
                faults_applied: self.faults.applied,
                mean_compute_us: self.telemetry.mean_compute_us(),
            },
            sensors_received: self.sensors_received,
            sensors_seq_gaps: gaps.sensors,
            setpoints_received: self.setpoints_received,
            setpoint_seq_gaps: gaps.setpoints,
            node: *self.node.stats(),
            memory: memory(),
        })
    }
}
