//! The estimator node: Sensors in, one Estimate per Sensors tick out, from the sensors alone
//! (never the simulator's truth).
//!
//! Per tick: a repeated tick is answered from the cache; a sample with a non-finite value is
//! counted and the last good reading is used instead; a bit-identical IMU repeat (a hung board,
//! [`FrozenSensorDetector`]) holds the attitude; otherwise the attitude filter and leg odometry
//! step ([`Estimator`]). An estimator whose first sample is not tick 0 joined a run under way
//! (a restart) and starts from a level attitude.

use super::{LastAnswer, Seen};
use crate::config::Config;
use crate::control::estimator::{Estimator, SensorReading};
use crate::control::frozen_sensor::FrozenSensorDetector;
use crate::data::logs::EstimateRecord;
use crate::data::messages::{Estimate, Sensors};
use crate::robot::RobotModel;
use crate::run::params::{NodeParams, Owner, ParamError, ScriptedParam};

/// The answer to one Sensors sample (a repeat is not logged again).
pub type EstimatorAnswer = super::Answer<Estimate>;

impl super::Answer<Estimate> {
    /// Its row of `estimate.csv` (degrees, as the log is written).
    pub fn record(&self) -> EstimateRecord {
        let [r, p, y] = self.sample.roll_pitch_yaw;
        EstimateRecord {
            tick: self.tick,
            time_s: self.sim_time,
            roll_deg: r.to_degrees(),
            pitch_deg: p.to_degrees(),
            yaw_deg: y.to_degrees(),
            velocity_mps: self.sample.body_velocity,
            height_m: self.sample.body_height,
        }
    }
}

/// Something worth a line in the service's log.
#[derive(Debug, Clone, PartialEq)]
pub enum EstimatorEvent {
    /// A sample with a non-finite value (the first three are reported).
    InvalidSample(String),
    /// The first sample was `tick`, not 0: a restarted estimator, starting level.
    JoinedMidRun { tick: u64 },
    /// A scripted parameter change its rules refused (skipped).
    ParamRefused(ParamError),
}

impl std::fmt::Display for EstimatorEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EstimatorEvent::InvalidSample(why) => f.write_str(why),
            EstimatorEvent::JoinedMidRun { tick } => {
                write!(f, "joined the run at tick {tick}: starting from a level attitude")
            }
            EstimatorEvent::ParamRefused(e) => write!(f, "a scripted parameter change is refused: {e}"),
        }
    }
}

/// The node's counters (the service adds its ports' counts in `estimator.stats.json`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct EstimatorStats {
    /// Samples with a non-finite value.
    pub invalid_samples: u64,
    /// Re-sent ticks answered from the cache.
    pub repeated_inputs: u64,
    /// Ticks on which the IMU repeated itself bit for bit and the attitude was held.
    pub frozen_sensor_ticks: u64,
}

/// See the module documentation.
pub struct EstimatorNode {
    robot: RobotModel,
    estimator: Estimator,
    /// Control period, s.
    dt: f64,
    frozen: FrozenSensorDetector,
    last_reading: Option<SensorReading>,
    last_answer: LastAnswer<Estimate>,
    params: NodeParams,
    stats: EstimatorStats,
    events: Vec<EstimatorEvent>,
}

impl EstimatorNode {
    pub fn new(config: &Config, robot: &RobotModel) -> Self {
        EstimatorNode {
            robot: robot.clone(),
            estimator: Estimator::new(config.estimator, config.body_height),
            dt: config.dt(),
            frozen: FrozenSensorDetector::new(config.watchdog_ticks, config.sensors.gyro_noise > 0.0),
            last_reading: None,
            last_answer: LastAnswer::default(),
            params: NodeParams::new(Owner::Estimator, config),
            stats: EstimatorStats::default(),
            events: Vec::new(),
        }
    }

    /// The answer to `sensors`; none for a tick older than the last answered one, or for an
    /// invalid first sample (there is no good reading yet to fall back on).
    pub fn step(&mut self, sensors: &Sensors) -> Option<EstimatorAnswer> {
        let (tick, sim_time) = (sensors.header.tick, sensors.header.sim_time);
        match self.last_answer.check(tick) {
            Seen::Repeat(estimate) => {
                self.stats.repeated_inputs += 1;
                return Some(EstimatorAnswer { sample: estimate, tick, sim_time, repeat: true, compute_ns: 0 });
            }
            Seen::Old => return None,
            Seen::New => {}
        }
        // An invalid sample (NaN from a broken sensor) is counted and the last good one reused.
        let reading = match sensors.to_reading() {
            Ok(r) => r,
            Err(e) => {
                self.stats.invalid_samples += 1;
                if self.stats.invalid_samples <= 3 {
                    self.events.push(EstimatorEvent::InvalidSample(e.to_string()));
                }
                self.last_reading?
            }
        };
        if self.last_reading.is_none() && tick > 0 {
            self.events.push(EstimatorEvent::JoinedMidRun { tick });
            self.estimator.joining_mid_run();
        }
        self.last_reading = Some(reading);
        let (changed, refused) = self.params.take_due(tick, sim_time);
        if let Some(config) = changed {
            self.estimator.set_gains(config.estimator);
        }
        self.events.extend(refused.into_iter().map(EstimatorEvent::ParamRefused));
        let start = std::time::Instant::now();
        // A bit-identical IMU repeat (a hung board) carries no news: hold the attitude.
        let state = if self.frozen.frozen(&sensors.gyro, &sensors.accel) {
            self.stats.frozen_sensor_ticks += 1;
            self.estimator.hold_stale()
        } else {
            self.estimator.step(&self.robot, &reading, self.dt)
        };
        let estimate = Estimate {
            drives_damping_ticks: sensors.drives_damping_ticks,
            ..Estimate::from_state(Default::default(), &state)
        };
        self.last_answer.record(tick, estimate);
        Some(EstimatorAnswer {
            sample: estimate,
            tick,
            sim_time,
            repeat: false,
            compute_ns: start.elapsed().as_nanos() as u64,
        })
    }

    /// Follow a launch file's `[[param]]` entries (this node's keys among them).
    pub fn set_param_script(&mut self, script: &[ScriptedParam]) {
        self.params.set_script(script);
    }

    /// The events since the last call, oldest first.
    pub fn drain_events(&mut self) -> std::vec::Drain<'_, EstimatorEvent> {
        self.events.drain(..)
    }

    pub fn stats(&self) -> &EstimatorStats {
        &self.stats
    }
}

super::tunable!(EstimatorNode, Estimator);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::messages::Header;
    use std::path::Path;

    fn node() -> EstimatorNode {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let config = Config::load(&root.join("assets/quadvtc.toml")).unwrap();
        let robot = RobotModel::from_urdf_file(&config.urdf).unwrap();
        EstimatorNode::new(&config, &robot)
    }

    /// A robot standing level and still: gravity on the accelerometer, a little gyro noise.
    fn standing(tick: u64) -> Sensors {
        let header = Header { seq: tick, tick, sim_time: tick as f64 * 1e-3, send_time_ns: 0 };
        let q = [0.0, 0.5, -1.0, 0.0, 0.5, -1.0, 0.0, 0.5, -1.0, 0.0, 0.5, -1.0];
        Sensors {
            header,
            joint_angles: q,
            gyro: [1e-6 * (tick % 7) as f64, 0.0, 0.0],
            accel: [0.0, 0.0, 9.81],
            contacts: [1; 4],
            ..Default::default()
        }
    }

    #[test]
    fn a_repeated_tick_is_answered_from_the_cache_and_an_old_one_not_at_all() {
        let mut n = node();
        let first = n.step(&standing(0)).unwrap();
        n.step(&standing(1)).unwrap();
        let again = n.step(&standing(1)).unwrap();
        assert!(again.repeat && !first.repeat);
        assert_eq!(n.step(&standing(0)), None);
        assert_eq!(n.stats().repeated_inputs, 1);
    }

    #[test]
    fn a_nan_sample_reuses_the_last_good_reading_and_is_reported() {
        let mut n = node();
        let good = n.step(&standing(0)).unwrap();
        let mut broken = standing(1);
        broken.gyro[1] = f64::NAN;
        let answer = n.step(&broken).unwrap();
        assert!(answer.sample.roll_pitch_yaw.iter().all(|v| v.is_finite()));
        assert!((answer.sample.body_height - good.sample.body_height).abs() < 1e-3);
        assert_eq!(n.stats().invalid_samples, 1);
        assert!(matches!(n.drain_events().next(), Some(EstimatorEvent::InvalidSample(why)) if why.contains("gyro")));
    }

    #[test]
    fn an_invalid_first_sample_gets_no_answer() {
        let mut n = node();
        let mut broken = standing(0);
        broken.accel[2] = f64::INFINITY;
        assert_eq!(n.step(&broken), None);
    }

    #[test]
    fn a_frozen_imu_holds_the_attitude() {
        let mut n = node();
        let mut held = Vec::new();
        for tick in 0..8 {
            let mut s = standing(tick);
            s.gyro = [0.3, 0.0, 0.0];
            held.push(n.step(&s).unwrap().sample.roll_pitch_yaw[0]);
        }
        // From the third repeat on, no new information: the roll estimate stops moving.
        assert_eq!(n.stats().frozen_sensor_ticks, 5);
        assert!(held[3..].windows(2).all(|w| w[0] == w[1]), "{held:?}");
        assert!(held[1] != held[0], "a live gyro of 0.3 rad/s moves the roll estimate: {held:?}");
    }

    #[test]
    fn an_estimator_joining_a_run_starts_level_and_says_so() {
        let mut n = node();
        let answer = n.step(&standing(700)).unwrap();
        assert_eq!(n.drain_events().collect::<Vec<_>>(), vec![EstimatorEvent::JoinedMidRun { tick: 700 }]);
        assert!(answer.sample.roll_pitch_yaw[0].abs() < 1e-3);
        // Its log row is the estimate in degrees.
        assert!((answer.record().roll_deg - answer.sample.roll_pitch_yaw[0].to_degrees()).abs() < 1e-12);
    }
}
