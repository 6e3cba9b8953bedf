//! The controller node: Sensors and Setpoints in, one Command answering each Sensors sample out.
//!
//! Per Sensors tick, in order: a repeated tick is answered from the cache; the set-point of the
//! same tick is tracked by the run's control law ([`crate::control::laws`], in [`Controller`])
//! after the recovery blend ([`RecoveryBlend`]). In real time a set-point that has not come
//! within [`SETPOINT_WAIT_PERIODS`] control periods of the Sensors' send is replaced by the
//! newest one, and a newest one `watchdog_ticks` or more old, or none at all, gets the safe damping torque (the watchdog). A
//! bit-identical IMU repeat (a hung sensor board, [`FrozenSensorDetector`]) gets it too. In
//! lockstep, and in a real-time run's first [`REALTIME_WARMUP_TICKS`], the node waits for the
//! matching set-point however long it takes.

use super::{Clock, ControllerKind, LastAnswer, Seen, REALTIME_WARMUP_TICKS};
use crate::config::Config;
use crate::control::controller::{Controller, RecoveryBlend};
use crate::control::frozen_sensor::FrozenSensorDetector;
use crate::data::messages::{ChainStamps, Command, Mode, Sensors, Setpoint};
use crate::robot::RobotModel;
use crate::run::params::{NodeParams, Owner, ParamError};
use std::collections::VecDeque;

/// In real time, a Sensors sample whose set-point has not come this many control periods after
/// it was sent is answered with the newest set-point: short enough that the answer and the
/// physics step still fit in the tick at any control rate (0.3 ms at 1 kHz).
pub const SETPOINT_WAIT_PERIODS: f64 = 0.3;

/// How many set-points the node keeps to match against Sensors ticks.
const SETPOINTS_KEPT: usize = 16;

/// One Command to send.
pub type ControllerAnswer = super::Answer<Command>;

/// Something worth a line in the service's log.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerEvent {
    /// The node went into (`true`) or out of safe damping at `tick`.
    SafeMode { tick: u64, entered: bool },
    /// A scripted parameter change its rules refused (skipped).
    ParamRefused(ParamError),
    /// After an outage, the set-point is blended in from where the joints are, over `over_s` s.
    Blended { tick: u64, over_s: f64 },
}

/// The node's counters (the service adds its ports' counts to them in `controller.stats.json`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ControllerStats {
    /// Commands computed (repeats not included).
    pub commands_sent: u64,
    /// Real time: ticks answered with the newest set-point because their own had not come.
    pub stale_setpoints: u64,
    /// Ticks answered with the safe damping torque, for any reason.
    pub safe_ticks: u64,
    /// Ticks whose VTC torque was not finite (answered with the damping torque).
    pub non_finite_ticks: u64,
    /// Re-sent Sensors ticks answered from the cache.
    pub repeated_inputs: u64,
    /// Ticks answered by the watchdog: no set-point, or one `watchdog_ticks` or more old.
    pub watchdog_safe_ticks: u64,
    /// Real time: Sensors ticks left unanswered because a newer one was already waiting (the
    /// controller fell behind; physics has stepped past them).
    #[serde(default)]
    pub skipped_ticks: u64,
    /// Entries into and exits from safe damping.
    pub mode_changes: u64,
    /// Ticks from the newest set-point to the last entry into safe mode.
    pub safe_reaction_ticks: Option<u64>,
    /// Ticks the node answered after the newest set-point's, up to the last entry into safe
    /// mode, that entry included: the watchdog's own reaction. A tick physics stepped past while
    /// this process did not run (a stall of the machine) counts in `safe_reaction_ticks` only.
    #[serde(default)]
    pub safe_reaction_answered_ticks: Option<u64>,
    /// Ticks answered with the damping torque because the IMU repeated itself bit for bit.
    pub frozen_sensor_ticks: u64,
    /// Times the set-point was blended in after an outage.
    pub recovery_blends: u64,
    /// Ticks damped because the planner asked it after a fall ([`Mode::Damp`]; not a fault, not
    /// in `safe_ticks`).
    #[serde(default)]
    pub fallen_damping_ticks: u64,
}

/// See the module documentation.
pub struct ControllerNode {
    clock: Clock,
    params: NodeParams,
    robot: RobotModel,
    controller: Controller,
    blend: RecoveryBlend,
    /// The blend's length, s.
    blend_s: f64,
    frozen: FrozenSensorDetector,
    watchdog_ticks: u64,
    /// How long the first set-point of a controller joining a running stack (a restart) may take,
    /// ns: its first ticks are slow (cold caches, first touches of shared memory), and before
    /// that set-point there is no plan to go stale.
    first_setpoint_wait_ns: u64,
    pending: VecDeque<Sensors>,
    /// Send time of the newest Sensors sample seen, ns: in real time the service reads Sensors
    /// when a set-point wakes it, or at the latest by the next sample's answer deadline.
    newest_sensors_ns: Option<u64>,
    /// The control period, ns.
    period_ns: u64,
    /// [`SETPOINT_WAIT_PERIODS`] of it, ns.
    setpoint_wait_ns: u64,
    setpoints: VecDeque<Setpoint>,
    last_answer: LastAnswer<Command>,
    in_safe_mode: bool,
    /// The newest set-point's tick when the last tick was answered, and how many ticks past it
    /// have been answered since.
    answered_past_newest: (Option<u64>, u64),
    stats: ControllerStats,
    events: Vec<ControllerEvent>,
}

impl ControllerNode {
    /// A node tracking with `kind`'s law ([`crate::control::laws`]).
    pub fn new(config: &Config, robot: &RobotModel, kind: ControllerKind, clock: Clock) -> Self {
        let effort = crate::control::laws::effort_limits(robot);
        ControllerNode {
            clock,
            params: NodeParams::new(Owner::Controller, config),
            robot: robot.clone(),
            controller: Controller::new(
                (kind.law().build)(config, robot),
                effort,
                std::array::from_fn(|i| config.safe_kd[i % 3]),
            ),
            blend: RecoveryBlend::new(config.recovery_blend),
            blend_s: config.recovery_blend,
            frozen: FrozenSensorDetector::new(config.watchdog_ticks, config.sensors.gyro_noise > 0.0),
            watchdog_ticks: u64::from(config.watchdog_ticks),
            first_setpoint_wait_ns: (f64::from(config.watchdog_ticks) * config.dt() * 1e9) as u64,
            pending: VecDeque::with_capacity(SETPOINTS_KEPT),
            newest_sensors_ns: None,
            period_ns: (config.dt() * 1e9) as u64,
            setpoint_wait_ns: (SETPOINT_WAIT_PERIODS * config.dt() * 1e9).round() as u64,
            setpoints: VecDeque::with_capacity(SETPOINTS_KEPT),
            last_answer: LastAnswer::default(),
            in_safe_mode: false,
            answered_past_newest: (None, 0),
            stats: ControllerStats::default(),
            events: Vec::new(),
        }
    }

    /// A Sensors sample arrived; it is answered by [`step`](Self::step), in order of arrival.
    pub fn sensors(&mut self, sample: Sensors) {
        self.newest_sensors_ns =
            Some(self.newest_sensors_ns.map_or(sample.header.send_time_ns, |t| t.max(sample.header.send_time_ns)));
        self.pending.push_back(sample);
    }

    /// A Setpoint arrived.
    pub fn setpoint(&mut self, sample: Setpoint) {
        if self.setpoints.len() == SETPOINTS_KEPT {
            self.setpoints.pop_front();
        }
        self.setpoints.push_back(sample);
    }

    /// Answer every Sensors sample that can be answered at `now_ns` (CLOCK_MONOTONIC, the clock
    /// of `header.send_time_ns`), appending to `out`. `corrupt` sees each set-point just before
    /// it is tracked, with the simulation time of the tick (the scaffold's fault injection).
    /// Returns, in real time, when a sample still waiting for its set-point stops waiting (ns):
    /// step again then at the latest.
    pub fn step(
        &mut self,
        now_ns: u64,
        out: &mut Vec<ControllerAnswer>,
        corrupt: &mut dyn FnMut(f64, &mut Setpoint),
    ) -> Option<u64> {
        // Before the first set-point, wait up to the watchdog's ticks for it.
        let wait_ns = if self.setpoints.is_empty() { self.first_setpoint_wait_ns } else { self.setpoint_wait_ns };
        // Real time, behind: physics has stepped past every tick but the newest, so only the
        // newest is answered; answering each in turn keeps a slowed controller behind long after
        // the slowness ends, while the drives damp (docs/reliability.md).
        if self.clock == Clock::Realtime {
            while self.pending.len() > 1 {
                self.pending.pop_front();
                self.stats.skipped_ticks += 1;
            }
        }
        while let Some(sensors) = self.pending.front().copied() {
            let tick = sensors.header.tick;
            match self.last_answer.check(tick) {
                Seen::Repeat(command) => {
                    self.pending.pop_front();
                    self.stats.repeated_inputs += 1;
                    out.push(ControllerAnswer {
                        sample: command,
                        tick,
                        sim_time: sensors.header.sim_time,
                        repeat: true,
                        compute_ns: 0,
                    });
                    continue;
                }
                Seen::Old => {
                    self.pending.pop_front();
                    continue;
                }
                Seen::New => {}
            }
            let on_deadline = self.clock == Clock::Realtime && tick >= REALTIME_WARMUP_TICKS;
            let waited_out = on_deadline && now_ns.saturating_sub(sensors.header.send_time_ns) > wait_ns;
            let setpoint = match self.setpoints.iter().rev().find(|p| p.header.tick == tick) {
                Some(p) => Some(*p),
                None if waited_out => {
                    self.stats.stale_setpoints += 1;
                    self.setpoints.back().copied()
                }
                None if on_deadline => return Some(sensors.header.send_time_ns + wait_ns),
                None => return None,
            };
            // Watchdog (real time): no set-point at all, or one `watchdog_ticks` or more old.
            let setpoint =
                setpoint.filter(|p| !on_deadline || tick.saturating_sub(p.header.tick) < self.watchdog_ticks);
            self.pending.pop_front();
            self.take_params(tick, sensors.header.sim_time);
            let start = std::time::Instant::now();
            let command = self.answer(&sensors, setpoint, now_ns, corrupt);
            self.last_answer.record(tick, command);
            self.stats.commands_sent += 1;
            let compute_ns = start.elapsed().as_nanos() as u64;
            out.push(ControllerAnswer {
                sample: command,
                tick,
                sim_time: sensors.header.sim_time,
                repeat: false,
                compute_ns,
            });
        }
        match self.clock {
            Clock::Lockstep => None,
            Clock::Realtime => Some(self.next_answer_deadline_ns(now_ns, wait_ns)),
        }
    }

    /// Follow a launch file's `[[param]]` entries (this node's keys among them).
    pub fn set_param_script(&mut self, script: &[crate::run::params::ScriptedParam]) {
        self.params.set_script(script);
    }

    fn take_params(&mut self, tick: u64, t: f64) {
        let (changed, errors) = self.params.take_due(tick, t);
        if let Some(config) = changed {
            self.controller.law.configure(config);
        }
        self.events.extend(errors.into_iter().map(ControllerEvent::ParamRefused));
    }

    /// Real time, nothing pending: when the next Sensors sample, due a period after the newest,
    /// must be answered even without its set-point. The service does not wake on Sensors (such
    /// a wake-up comes before the estimator's and costs every tick a context switch on the
    /// chain's core; docs/benchmarks.md), so this is when it reads them if no set-point came.
    /// Physics late: look again a wait from now.
    fn next_answer_deadline_ns(&self, now_ns: u64, wait_ns: u64) -> u64 {
        match self.newest_sensors_ns {
            Some(sent) if sent + self.period_ns + wait_ns > now_ns => sent + self.period_ns + wait_ns,
            _ => now_ns + wait_ns,
        }
    }

    fn answer(
        &mut self,
        sensors: &Sensors,
        setpoint: Option<Setpoint>,
        now_ns: u64,
        corrupt: &mut dyn FnMut(f64, &mut Setpoint),
    ) -> Command {
        let (tick, t) = (sensors.header.tick, sensors.header.sim_time);
        let (torques, safe) = match setpoint {
            // A sensor repeating itself bit for bit (a hung sensor board) is stale input: the
            // safe damping torque, on the last rates it reported.
            _ if self.frozen.frozen(&sensors.gyro, &sensors.accel) => {
                self.stats.frozen_sensor_ticks += 1;
                (self.controller.safe_torque(&sensors.joint_rates), true)
            }
            // Fallen and crouched: the planner asks for damping only.
            Some(p) if Mode::from_wire(p.mode) == Mode::Damp => {
                self.stats.fallen_damping_ticks += 1;
                (self.controller.safe_torque(&sensors.joint_rates), false)
            }
            Some(mut p) => {
                let blends_before = self.blend.blends;
                let (q_desired, rate_desired) = self.blend.apply(
                    &self.robot,
                    tick,
                    t,
                    sensors.drives_damping_ticks,
                    (p.q_desired, p.rate_desired),
                    &sensors.joint_angles,
                );
                if self.blend.blends > blends_before {
                    self.events.push(ControllerEvent::Blended { tick, over_s: self.blend_s });
                }
                p.q_desired = q_desired;
                p.rate_desired = rate_desired;
                corrupt(t, &mut p);
                self.controller.step(&crate::control::laws::JointInputs {
                    q_desired: &p.q_desired,
                    rate_desired: &p.rate_desired,
                    torque_ff: &p.torque_ff,
                    q: &sensors.joint_angles,
                    rate: &sensors.joint_rates,
                    standing_on_command: Mode::from_wire(p.mode) == Mode::Stand && p.command_stand == 1,
                })
            }
            None => {
                self.stats.watchdog_safe_ticks += 1;
                (self.controller.safe_torque(&sensors.joint_rates), true)
            }
        };
        let newest = self.setpoints.back().map(|p| p.header.tick);
        if newest != self.answered_past_newest.0 {
            self.answered_past_newest = (newest, 0);
        }
        if newest.is_some_and(|n| tick > n) {
            self.answered_past_newest.1 += 1;
        }
        if safe != self.in_safe_mode {
            self.in_safe_mode = safe;
            self.stats.mode_changes += 1;
            // Ticks from the newest set-point to this entry into safe mode (none before the first
            // set-point: at start-up there is no plan yet, nothing went stale).
            if safe {
                if let Some(newest) = self.setpoints.back() {
                    self.stats.safe_reaction_ticks = Some(tick.saturating_sub(newest.header.tick));
                    self.stats.safe_reaction_answered_ticks = Some(self.answered_past_newest.1);
                }
            }
            self.events.push(ControllerEvent::SafeMode { tick, entered: safe });
        }
        self.stats.safe_ticks += u64::from(safe);
        self.stats.non_finite_ticks = self.controller.non_finite_ticks;
        self.stats.recovery_blends = self.blend.blends;
        Command {
            torques,
            mode: match setpoint {
                Some(p) if !safe => p.mode,
                _ => Mode::Safe.wire(),
            },
            answers_sensors_seq: sensors.header.seq,
            // Only this tick's own chain: a stale set-point's stamps belong to another tick.
            chain: match setpoint {
                Some(p) if p.header.tick == tick => {
                    let mut chain = p.chain;
                    chain.sent_ns[1] = p.header.send_time_ns;
                    chain.took_ns[2] = now_ns;
                    chain
                }
                _ => ChainStamps::default(),
            },
            ..Default::default()
        }
    }

    /// The events since the last call, oldest first.
    pub fn drain_events(&mut self) -> std::vec::Drain<'_, ControllerEvent> {
        self.events.drain(..)
    }

    pub fn stats(&self) -> &ControllerStats {
        &self.stats
    }
}

impl std::fmt::Display for ControllerEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ControllerEvent::SafeMode { tick, entered: true } => {
                write!(f, "tick {tick}: safe damping mode (stale or bad inputs)")
            }
            ControllerEvent::SafeMode { tick, entered: false } => write!(f, "tick {tick}: tracking again"),
            ControllerEvent::Blended { tick, over_s } => {
                write!(f, "tick {tick}: set-point blended in from the joints over {over_s} s")
            }
            ControllerEvent::ParamRefused(e) => write!(f, "a scripted parameter change is refused: {e}"),
        }
    }
}

super::tunable!(ControllerNode, Controller);

#[cfg(test)]
mod tests;
