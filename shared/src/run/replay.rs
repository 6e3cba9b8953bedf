//! Replay: a run's recorded control path fed through the nodes again, open loop, in one process.
//!
//! The recorded Sensors are the world: nothing is simulated. From the estimator, each Sensors
//! tick goes through the [`EstimatorNode`], the [`PlannerNode`] (with the replayed controller's
//! Commands up to the previous tick, and the live velocity commands at the ticks they took effect
//! at) and the [`ControllerNode`], in the order the four processes run them in lockstep and
//! stamped as they stamp (`InProcessStack` does the same with a simulator); from the planner the
//! recorded Estimates stand in for the estimator's, from the controller the recorded Setpoints for
//! the planner's. Parameter changes the run logged (`params.log`) are applied at their ticks.
//!
//! A lockstep run replayed with its own config and code gives every stream back bit for bit
//! (wall-clock stamps aside); [`compare`] says where another config or code differs.

use crate::config::Config;
use crate::data::messages::{Command, Estimate, Sensors, SeqStamp, Setpoint, Stamped, VelocityCommand};
use crate::data::record::{self, RecordError, StreamFile, StreamHeader};
use crate::nodes::{Clock, ControllerAnswer, ControllerKind, ControllerNode, EstimatorNode, PlannerNode};
use crate::robot::RobotModel;
use crate::run::params::{Owner, ParamChange, Tunable};
use std::collections::BTreeMap;
use std::path::Path;

/// Where the replay starts: the first node fed from the recording's own outputs downstream.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ReplayFrom {
    /// Estimator, planner and controller, from the recorded Sensors.
    Estimator,
    /// Planner and controller, from the recorded Estimates.
    Planner,
    /// The controller, from the recorded Sensors and Setpoints.
    Controller,
}

impl std::str::FromStr for ReplayFrom {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "estimator" => Ok(ReplayFrom::Estimator),
            "planner" => Ok(ReplayFrom::Planner),
            "controller" => Ok(ReplayFrom::Controller),
            other => Err(format!("'{other}' is not one of estimator, planner, controller")),
        }
    }
}

impl std::fmt::Display for ReplayFrom {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ReplayFrom::Estimator => "estimator",
            ReplayFrom::Planner => "planner",
            ReplayFrom::Controller => "controller",
        })
    }
}

/// The streams of one recording, each in the order it was published (a re-sent tick kept once,
/// at its first sending).
#[derive(Debug, Clone, Default)]
pub struct Streams {
    pub sensors: Vec<Sensors>,
    pub estimate: Vec<Estimate>,
    pub setpoint: Vec<Setpoint>,
    pub command: Vec<Command>,
    pub velocity_command: Vec<VelocityCommand>,
}

fn first_per_tick<T: Stamped>(samples: Vec<T>) -> Vec<T> {
    let mut seen = std::collections::HashSet::new();
    samples.into_iter().filter(|s| seen.insert(s.header().tick)).collect()
}

/// Where one recorded stream ends.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StreamEnd {
    pub records: usize,
    pub last_tick: Option<u64>,
    /// Bytes after its last whole record (a writer that died mid-record), left out.
    pub dropped_bytes: u64,
}

fn read_up_to_cut<T: record::Recorded>(
    dir: &Path,
    ends: &mut BTreeMap<&'static str, StreamEnd>,
) -> Result<Vec<T>, RecordError> {
    let (file, dropped_bytes) = StreamFile::open_up_to_cut(&record::stream_path(dir, T::STREAM))?;
    let last_tick = (!file.is_empty()).then(|| file.tick(file.len() - 1));
    ends.insert(T::STREAM, StreamEnd { records: file.len(), last_tick, dropped_bytes });
    file.samples()
}

impl Streams {
    /// The recording in `dir` (a run directory, or a replay's output directory), every file
    /// checked first. A file cut short at its end (its writer died) is read up to its last
    /// whole record; where each stream ends is returned beside it.
    pub fn read(dir: &Path) -> Result<(Streams, BTreeMap<&'static str, StreamEnd>), RecordError> {
        let mut ends = BTreeMap::new();
        let streams = Streams {
            sensors: first_per_tick(read_up_to_cut(dir, &mut ends)?),
            estimate: first_per_tick(read_up_to_cut(dir, &mut ends)?),
            setpoint: first_per_tick(read_up_to_cut(dir, &mut ends)?),
            command: first_per_tick(read_up_to_cut(dir, &mut ends)?),
            // Several commands may take effect at one tick: all are kept.
            velocity_command: read_up_to_cut(dir, &mut ends)?,
        };
        Ok((streams, ends))
    }

    /// The last tick the whole chain recorded: the earliest end of the Sensors, Estimate,
    /// Setpoint and Command streams. A run in which a process died has its streams end at
    /// different ticks (the others ran on a moment, in real time); past this tick there is no
    /// chain to replay.
    pub fn chain_end(&self) -> Option<u64> {
        let ends = [
            self.sensors.last().map(|s| s.header.tick),
            self.estimate.last().map(|s| s.header.tick),
            self.setpoint.last().map(|s| s.header.tick),
            self.command.last().map(|s| s.header.tick),
        ];
        ends.into_iter().try_fold(u64::MAX, |end, last| last.map(|t| end.min(t)))
    }
}

/// Why a replay could not go on.
#[derive(Debug, Clone, PartialEq)]
pub enum ReplayError {
    /// The recording has no Sensors: nothing to replay.
    NoSensors,
    /// The planner's first plan is unreachable with this config.
    Unreachable { tick: u64, why: String },
    /// A logged parameter change this config refuses.
    Param { tick: u64, key: String, why: String },
}

impl std::fmt::Display for ReplayError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReplayError::NoSensors => f.write_str("the recording holds no Sensors sample"),
            ReplayError::Unreachable { tick, why } => {
                write!(f, "tick {tick}: the planner's first plan is unreachable: {why}")
            }
            ReplayError::Param { tick, key, why } => {
                write!(f, "tick {tick}: the logged change of {key} is refused: {why}")
            }
        }
    }
}

impl std::error::Error for ReplayError {}

/// The stamping of the replayed topics (Estimate, Setpoint, Command), as `Outbox::send`
/// stamps (send time 0).
#[derive(Default)]
struct Stamper([SeqStamp; 3]);

impl Stamper {
    fn stamp<T: Stamped>(&mut self, topic: usize, sample: T, tick: u64, sim_time: f64) -> T {
        self.0[topic].stamp(sample, tick, sim_time, 0)
    }
}

/// Replay `recorded` through the nodes of `robot` with `config` (`mode`'s controller), from
/// `from`, applying `params` (a run's logged parameter changes) at their ticks. Returns the
/// replayed streams (Sensors as recorded; upstream of `from`, the recorded streams).
pub fn replay(
    recorded: &Streams,
    config: &Config,
    robot: &RobotModel,
    mode: ControllerKind,
    from: ReplayFrom,
    params: &[ParamChange],
) -> Result<Streams, ReplayError> {
    if recorded.sensors.is_empty() {
        return Err(ReplayError::NoSensors);
    }
    // Up to the chain's end: a stream that goes on past it (the others ran on after a process
    // died) has nothing upstream to replay it from.
    let end = recorded.chain_end().unwrap_or(u64::MAX);
    let recorded = &Streams {
        sensors: recorded.sensors.iter().filter(|s| s.header.tick <= end).copied().collect(),
        estimate: recorded.estimate.iter().filter(|s| s.header.tick <= end).copied().collect(),
        setpoint: recorded.setpoint.iter().filter(|s| s.header.tick <= end).copied().collect(),
        command: recorded.command.iter().filter(|s| s.header.tick <= end).copied().collect(),
        velocity_command: recorded.velocity_command.iter().filter(|s| s.header.tick <= end).copied().collect(),
    };
    let mut estimator = EstimatorNode::new(config, robot);
    let mut planner = PlannerNode::new(config, robot, mode);
    let mut controller = ControllerNode::new(config, robot, mode, Clock::Lockstep);
    let estimates: BTreeMap<u64, Estimate> = recorded.estimate.iter().map(|e| (e.header.tick, *e)).collect();
    let setpoints: BTreeMap<u64, Setpoint> = recorded.setpoint.iter().map(|p| (p.header.tick, *p)).collect();
    let mut out = Streams { sensors: recorded.sensors.clone(), ..Default::default() };
    if from != ReplayFrom::Estimator {
        out.estimate = recorded.estimate.clone();
    }
    if from == ReplayFrom::Controller {
        out.setpoint = recorded.setpoint.clone();
        out.velocity_command = recorded.velocity_command.clone();
    }
    let mut velocity = recorded.velocity_command.iter().peekable();
    let mut changes = params.iter().peekable();
    let mut stamper = Stamper::default();
    let mut previous_command: Option<Command> = None;
    let mut answers: Vec<ControllerAnswer> = Vec::with_capacity(1);

    for sensors in &recorded.sensors {
        let (tick, sim_time) = (sensors.header.tick, sensors.header.sim_time);
        // Changes logged for this tick take effect before it, as they did in the run.
        while let Some(change) = changes.next_if(|c| c.tick <= tick) {
            let applied = match change.owner {
                Owner::Estimator => estimator.set_param(&change.key, &change.new),
                Owner::Planner => planner.set_param(&change.key, &change.new),
                Owner::Controller => controller.set_param(&change.key, &change.new),
            };
            applied.map_err(|e| ReplayError::Param {
                tick: change.tick,
                key: change.key.clone(),
                why: e.to_string(),
            })?;
        }
        let estimate = match from {
            ReplayFrom::Estimator => estimator.step(sensors).filter(|a| !a.repeat).map(|a| {
                let e = stamper.stamp(0, a.sample, tick, sim_time);
                out.estimate.push(e);
                e
            }),
            _ => estimates.get(&tick).copied(),
        };
        let setpoint = match (from, estimate) {
            (ReplayFrom::Controller, _) => setpoints.get(&tick).copied(),
            (_, None) => None,
            (_, Some(estimate)) => {
                if let Some(c) = previous_command.take() {
                    planner.command(&c);
                }
                while let Some(v) = velocity.next_if(|v| v.header.tick <= tick) {
                    planner.velocity_command(v);
                }
                let answer =
                    planner.step(&estimate).map_err(|e| ReplayError::Unreachable { tick, why: e.to_string() })?;
                out.velocity_command.extend(planner.drain_applied_commands());
                planner.drain_events().for_each(drop);
                answer.filter(|a| !a.repeat).map(|a| {
                    let p = stamper.stamp(1, a.sample, tick, sim_time);
                    out.setpoint.push(p);
                    p
                })
            }
        };
        // In lockstep the controller answers a tick once its set-point is there.
        if let Some(setpoint) = setpoint {
            controller.sensors(*sensors);
            controller.setpoint(setpoint);
            answers.clear();
            controller.step(0, &mut answers, &mut |_, _| {});
            controller.drain_events().for_each(drop);
            for a in answers.iter().filter(|a| !a.repeat) {
                let c = stamper.stamp(2, a.sample, a.tick, a.sim_time);
                out.command.push(c);
                previous_command = Some(c);
            }
        }
        estimator.drain_events().for_each(drop);
    }
    Ok(out)
}

/// How one field of a stream differs between the recording and the replay.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FieldDiff {
    /// Over the ticks both have.
    pub rms: f64,
    pub max: f64,
    pub first_differing_tick: u64,
}

/// How one stream differs.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StreamDiff {
    pub identical: bool,
    pub recorded: usize,
    pub replayed: usize,
    /// Ticks one side has and the other has not.
    pub ticks_only_recorded: usize,
    pub ticks_only_replayed: usize,
    /// Fields compared (the wall-clock stamps are not: they differ between any two runs).
    pub fields_compared: usize,
    pub fields_differing: usize,
    /// The differing fields, by name.
    pub fields: BTreeMap<String, FieldDiff>,
}

/// Compare two files of one stream, tick by tick up to `up_to_tick`: a field is identical when
/// its bits are.
pub fn compare(recorded: &StreamFile, replayed: &StreamFile, up_to_tick: u64) -> StreamDiff {
    let by_tick = |f: &StreamFile| -> BTreeMap<u64, usize> {
        let mut m = BTreeMap::new();
        for k in (0..f.len()).filter(|&k| f.tick(k) <= up_to_tick) {
            m.entry(f.tick(k)).or_insert(k);
        }
        m
    };
    let (a, b) = (by_tick(recorded), by_tick(replayed));
    let fields: Vec<_> = recorded.header.fields.iter().filter(|f| !StreamHeader::is_stamp(f)).collect();
    let mut sums: Vec<(f64, f64, Option<u64>, usize)> = vec![(0.0, 0.0, None, 0); fields.len()];
    for (tick, &i) in &a {
        let Some(&j) = b.get(tick) else { continue };
        let (pa, pb) = (recorded.payload(i), replayed.payload(j));
        for (n, f) in fields.iter().enumerate() {
            let w = f.kind.width();
            let s = &mut sums[n];
            s.3 += 1;
            if pa[f.offset..f.offset + w] == pb[f.offset..f.offset + w] {
                continue;
            }
            let d = f.kind.read(&pa[f.offset..]) - f.kind.read(&pb[f.offset..]);
            // NaN on one side only: as large a difference as there is.
            let d = if d.is_nan() { f64::INFINITY } else { d.abs() };
            s.0 += d * d;
            s.1 = s.1.max(d);
            s.2.get_or_insert(*tick);
        }
    }
    let mut out = BTreeMap::new();
    for (f, (sq, max, first, n)) in fields.iter().zip(sums) {
        if let Some(first) = first {
            out.insert(
                f.name.clone(),
                FieldDiff { rms: (sq / n.max(1) as f64).sqrt(), max, first_differing_tick: first },
            );
        }
    }
    let only_a = a.keys().filter(|t| !b.contains_key(t)).count();
    let only_b = b.keys().filter(|t| !a.contains_key(t)).count();
    StreamDiff {
        identical: out.is_empty() && only_a == 0 && only_b == 0,
        recorded: a.len(),
        replayed: b.len(),
        ticks_only_recorded: only_a,
        ticks_only_replayed: only_b,
        fields_compared: fields.len(),
        fields_differing: out.len(),
        fields: out,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replay_from_reads_and_prints_by_name() {
        assert_eq!("planner".parse::<ReplayFrom>(), Ok(ReplayFrom::Planner));
        assert_eq!(ReplayFrom::Controller.to_string(), "controller");
        assert!("physics".parse::<ReplayFrom>().unwrap_err().contains("estimator, planner, controller"));
    }
}
