//! The samples the processes exchange over iceoryx2, each defined once, here.
//!
//! Every type is fixed-size `#[repr(C)]` with iceoryx2's `ZeroCopySend` and an explicit, stable
//! type name, so a publisher and a subscriber built separately agree on it. Every sample begins
//! with a [`Header`]: sequence number, simulation tick and time, and a monotonic send time.
//! Units SI, frames as named per field; joint arrays are leg-major in `LegId` order (lf, rf, lh,
//! rh) × (side swing, hip, knee), URDF joint convention. Booleans travel as `u8` (0/1) so that any
//! byte pattern a peer writes is a valid value.

use crate::control::estimator::{SensorReading, StateEstimate};
use crate::control::planner::Plan;
use iceoryx2::prelude::*;
use nalgebra::{UnitQuaternion, Vector3};

mod params;
mod world;
pub use params::{ParamChangeEvent, ParamOp, ParamRequest, ParamResponse};
pub use world::PushRequest;

/// Service names and their iceoryx2 settings, in one place.
pub mod services {
    /// Topic names (each also has an event service of the same name for wake-ups).
    pub const SENSORS: &str = "quadvtc/sensors";
    pub const TRUTH: &str = "quadvtc/truth";
    pub const ESTIMATE: &str = "quadvtc/estimate";
    pub const SETPOINT: &str = "quadvtc/setpoint";
    pub const COMMAND: &str = "quadvtc/command";
    pub const TELEMETRY: &str = "quadvtc/telemetry";
    pub const VELOCITY_COMMAND: &str = "quadvtc/velocity_command";
    /// Pushes asked for on a running stack (`quadvtc push`), to physics.
    pub const PUSH: &str = "quadvtc/push";
    /// Parameter changes as the nodes applied them (for the viewer; `params.log` has them too).
    pub const PARAM_CHANGE: &str = "quadvtc/param_change";
    /// The request-response service of a node's live parameters: this and the node's name.
    pub const PARAM_SERVICE_PREFIX: &str = "quadvtc/param/";

    /// Samples a late-joining subscriber receives on connect: none — control data is only
    /// meaningful for the tick it belongs to.
    pub const HISTORY_SIZE: usize = 0;
    /// Samples a control subscriber may hold unread (it reads every tick).
    pub const SUBSCRIBER_BUFFER_SIZE: usize = 16;
    /// The most any subscriber may hold: the viewer's, which reads on a timer (about 7 lockstep
    /// ticks a millisecond) and may fall behind, and then loses the oldest (safe overflow)
    /// instead of blocking anyone.
    pub const SUBSCRIBER_MAX_BUFFER_SIZE: usize = 128;
    /// One publisher per topic, except telemetry (one per service).
    pub const MAX_PUBLISHERS: usize = 1;
    pub const MAX_TELEMETRY_PUBLISHERS: usize = 8;
    /// Velocity commands: a teleop, a bridge and a tool at once.
    pub const MAX_COMMAND_PUBLISHERS: usize = 4;
    /// Subscribers per topic: the control consumers, the viewer, the launcher.
    pub const MAX_SUBSCRIBERS: usize = 8;
    /// Processes in one run: five services and the launcher, with room for tools.
    pub const MAX_NODES: usize = 16;
}

/// Text in a fixed-size field: UTF-8, cut to fit at a character boundary, NUL-padded.
pub fn fixed_text<const N: usize>(text: &str) -> [u8; N] {
    let mut out = [0u8; N];
    let mut end = text.len().min(N);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    out[..end].copy_from_slice(&text.as_bytes()[..end]);
    out
}

/// The text of a fixed-size field, up to its first NUL (invalid UTF-8 replaced).
pub fn text_of(bytes: &[u8]) -> String {
    let end = bytes.iter().position(|&b| b == 0).unwrap_or(bytes.len());
    String::from_utf8_lossy(&bytes[..end]).into_owned()
}

/// Leading fields of every sample.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[repr(C)]
#[type_name("quadvtc::Header")]
pub struct Header {
    /// Per-publisher sequence number, from 0, +1 per sample.
    pub seq: u64,
    /// Simulation tick the sample belongs to.
    pub tick: u64,
    /// Simulation time of that tick, s.
    pub sim_time: f64,
    /// Monotonic clock at send (CLOCK_MONOTONIC), ns.
    pub send_time_ns: u64,
}

/// When each stage of one tick's chain took its input and sent its answer (CLOCK_MONOTONIC, ns;
/// 0 where a stage did not stamp, as in one process). Estimate, Setpoint and Command carry it
/// on, each stage adding its own, so physics can tell where a tick's time went
/// ([`crate::data::stats::ChainProfileUs`]). Index: 0 estimator, 1 planner, 2 controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[repr(C)]
pub struct ChainStamps {
    /// When the stage woke and took the sample it answers.
    pub took_ns: [u64; 3],
    /// When the stage sent its answer (its output's `header.send_time_ns`, copied on).
    pub sent_ns: [u64; 3],
}

/// physics → estimator, controller: what the robot's sensors report.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[repr(C)]
#[type_name("quadvtc::Sensors")]
pub struct Sensors {
    pub header: Header,
    /// Encoder angles, rad.
    pub joint_angles: [f64; 12],
    /// Joint rates, rad/s.
    pub joint_rates: [f64; 12],
    /// IMU angular rate, body frame, rad/s.
    pub gyro: [f64; 3],
    /// IMU specific force, body frame, m/s².
    pub accel: [f64; 3],
    /// Foot contact switches (0/1), lf, rf, lh, rh.
    pub contacts: [u8; 4],
    /// Consecutive steps, up to this sample, on which the drives applied the safe damping torque
    /// instead of a tracking command: no command came in time (physics's watchdog), or the
    /// command was a safe-mode one. A drive reports what it applied; a controller that believes
    /// it was tracking learns from this that its commands did not get through.
    pub drives_damping_ticks: u32,
}

/// physics → evaluation and viewer only (never a control service): the simulator's truth.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[repr(C)]
#[type_name("quadvtc::Truth")]
pub struct Truth {
    pub header: Header,
    /// Body origin in the world, m.
    pub body_position: [f64; 3],
    /// Body → world, quaternion (x, y, z, w).
    pub body_attitude_xyzw: [f64; 4],
    /// World frame, m/s.
    pub body_linear_velocity: [f64; 3],
    /// World frame, rad/s.
    pub body_angular_velocity: [f64; 3],
    pub joint_angles: [f64; 12],
    pub joint_rates: [f64; 12],
    /// Foot-sphere centres in the world, m, lf, rf, lh, rh.
    pub foot_positions: [[f64; 3]; 4],
    /// Ground normal force on each foot, N.
    pub foot_normal_forces: [f64; 4],
    /// Torques applied in the last step after clamping, N·m.
    pub applied_torques: [f64; 12],
}

/// estimator → planner, controller.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[repr(C)]
#[type_name("quadvtc::Estimate")]
pub struct Estimate {
    pub header: Header,
    /// Body → world, quaternion (x, y, z, w).
    pub attitude_xyzw: [f64; 4],
    /// Roll, pitch, yaw of the same attitude, rad.
    pub roll_pitch_yaw: [f64; 3],
    /// Bias-corrected body rate, body frame, rad/s.
    pub angular_rate: [f64; 3],
    /// World frame, m/s.
    pub body_velocity: [f64; 3],
    /// Body origin above the ground, m.
    pub body_height: f64,
    /// Contacts the estimate used (0/1).
    pub contacts: [u8; 4],
    /// The ground's unit normal under the feet, world frame (all zero: not known, level).
    pub ground_normal: [f64; 3],
    /// [`Sensors::drives_damping_ticks`] of the sample this estimate answers, passed on to the
    /// planner, which holds the stand after a long outage at the drives.
    pub drives_damping_ticks: u32,
    pub chain: ChainStamps,
}

/// What the stack is doing, as [`Setpoint::mode`] and [`Command::mode`] carry it (a `u32` on the
/// wire: [`Mode::wire`], [`Mode::from_wire`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The start-up stand (or the stand the planner holds after an outage).
    Stand,
    /// Walking the gait.
    Walk,
    /// The controller answered with the safe damping torque.
    Safe,
    /// Fallen: the legs fold into the crouch ([`crate::control::fall`]).
    Crouch,
    /// Fallen and crouched: the joints are only damped.
    Damp,
}

impl Mode {
    pub fn wire(self) -> u32 {
        match self {
            Mode::Stand => 0,
            Mode::Walk => 1,
            Mode::Safe => 2,
            Mode::Crouch => 3,
            Mode::Damp => 4,
        }
    }

    /// An unknown value reads as `Safe`, the conservative meaning: nothing is tracking.
    pub fn from_wire(value: u32) -> Mode {
        match value {
            0 => Mode::Stand,
            1 => Mode::Walk,
            3 => Mode::Crouch,
            4 => Mode::Damp,
            _ => Mode::Safe,
        }
    }
}

/// planner → controller.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[repr(C)]
#[type_name("quadvtc::Setpoint")]
pub struct Setpoint {
    pub header: Header,
    /// Joint angle set-points, rad.
    pub q_desired: [f64; 12],
    /// Joint rate set-points, rad/s.
    pub rate_desired: [f64; 12],
    /// Gait phase of the lf leg in [0, 1).
    pub phase: f64,
    /// Foot targets in the body frame, m.
    pub foot_targets: [[f64; 3]; 4],
    /// Posture correction (roll, pitch, yaw), rad.
    pub posture_correction: [f64; 3],
    /// A [`Mode`] on the wire.
    pub mode: u32,
    /// Legs the plan has in the air (0/1), lf, rf, lh, rh.
    pub swing: [u8; 4],
    /// Stance-load feed-forward torques the controller adds to its law, N·m.
    pub torque_ff: [f64; 12],
    pub chain: ChainStamps,
    /// The body velocity the gait steps with (vx, vy in m/s, yaw rate in rad/s; heading frame).
    pub body_velocity: [f64; 3],
    /// The heading the posture loop holds, rad.
    pub heading: f64,
    /// The command in force was scaled down to what the legs reach (0/1).
    pub command_clamped: u8,
    /// The command in force: stand (0/1), else this velocity (vx, vy in m/s, yaw rate in rad/s,
    /// as asked, within the legs' reach); where it came from (0 none yet: the gait's own walk,
    /// 1 a script, 2 live, 3 a live command's timeout); how many commands took effect so far.
    pub command_stand: u8,
    pub command_source: u8,
    pub command_target: [f64; 3],
    pub commands_applied: u64,
    /// Where each swing foot is to land, body frame, m (on the ground where the body is now; the
    /// foot target in stance).
    pub foot_landings: [[f64; 3]; 4],
}

/// controller → physics.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[repr(C)]
#[type_name("quadvtc::Command")]
pub struct Command {
    pub header: Header,
    /// Joint torques, N·m.
    pub torques: [f64; 12],
    /// A [`Mode`] on the wire.
    pub mode: u32,
    /// `header.seq` of the Sensors sample this command answers.
    pub answers_sensors_seq: u64,
    pub chain: ChainStamps,
}

/// teleop, bridge, tools → planner: what the body is asked to do. Held for the configured
/// `command.timeout_s`; send it again (e.g. at 10 Hz) to keep it.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[repr(C)]
#[type_name("quadvtc::VelocityCommand")]
pub struct VelocityCommand {
    pub header: Header,
    /// Heading frame (x forward, y left), m/s.
    pub vx: f64,
    pub vy: f64,
    /// About the vertical, counter-clockwise seen from above, rad/s.
    pub yaw_rate: f64,
    /// 1: stand (the velocities are ignored).
    pub stand: u8,
}

impl VelocityCommand {
    /// The sample that asks for `request` (header left for the sender to stamp).
    pub fn from_request(request: crate::control::command::Request) -> Self {
        match request {
            crate::control::command::Request::Walk(v) => {
                VelocityCommand { vx: v.vx, vy: v.vy, yaw_rate: v.yaw_rate, ..Default::default() }
            }
            crate::control::command::Request::Stand => VelocityCommand { stand: 1, ..Default::default() },
        }
    }

    pub fn request(&self) -> crate::control::command::Request {
        if self.stand != 0 {
            crate::control::command::Request::Stand
        } else {
            crate::control::command::Request::Walk(crate::control::command::BodyVelocity {
                vx: self.vx,
                vy: self.vy,
                yaw_rate: self.yaw_rate,
            })
        }
    }
}

/// every service → launcher, viewer: how the service is keeping up.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend, serde::Serialize, serde::Deserialize)]
#[repr(C)]
#[type_name("quadvtc::Telemetry")]
pub struct Telemetry {
    pub header: Header,
    /// Which service, as ASCII, zero-padded.
    pub service: [u8; 16],
    /// Compute time of the last tick, ns.
    pub compute_ns: u64,
    /// Samples received since start.
    pub samples_received: u64,
    /// Ticks whose input came late, or never.
    pub late_ticks: u64,
    pub missed_ticks: u64,
    /// Gaps in the input sequence numbers.
    pub seq_gaps: u64,
    /// Ticks answered in safe mode.
    pub safe_ticks: u64,
}

/// Every sample type: access to its [`Header`].
pub trait Stamped: Copy + Default + std::fmt::Debug + ZeroCopySend + 'static {
    /// Topic (service) name.
    const TOPIC: &'static str;
    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
}

/// One topic's stamping: each sample gets the topic's next sequence number (from 0), its tick,
/// its simulated time (s) and its send time (ns, [`Header::send_time_ns`]; 0 off the IPC path).
/// The one way headers are written: an iceoryx2 outbox, the in-process stack and replay use it.
#[derive(Debug, Clone, Copy, Default)]
pub struct SeqStamp {
    next_seq: u64,
}

impl SeqStamp {
    /// `sample` stamped as this topic's next one.
    pub fn stamp<T: Stamped>(&mut self, mut sample: T, tick: u64, sim_time: f64, send_time_ns: u64) -> T {
        *sample.header_mut() = Header { seq: self.next_seq, tick, sim_time, send_time_ns };
        self.next_seq += 1;
        sample
    }

    /// A sequence number used without a sample (a lost one: its receivers see the gap).
    pub fn skip(&mut self) {
        self.next_seq += 1;
    }
}

macro_rules! stamped {
    ($($t:ty => $topic:expr),* $(,)?) => {$(
        impl Stamped for $t {
            const TOPIC: &'static str = $topic;
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
        }
    )*};
}

stamped!(
    Sensors => services::SENSORS,
    Truth => services::TRUTH,
    Estimate => services::ESTIMATE,
    Setpoint => services::SETPOINT,
    Command => services::COMMAND,
    Telemetry => services::TELEMETRY,
    VelocityCommand => services::VELOCITY_COMMAND,
    PushRequest => services::PUSH,
    ParamChangeEvent => services::PARAM_CHANGE,
);

/// A field of a received sample that cannot be used.
#[derive(Debug, Clone, PartialEq)]
pub struct InvalidSample {
    pub topic: &'static str,
    pub field: &'static str,
    pub index: usize,
    pub value: f64,
}

impl std::fmt::Display for InvalidSample {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} sample: {}[{}] = {} is not finite", self.topic, self.field, self.index, self.value)
    }
}

impl std::error::Error for InvalidSample {}

fn finite(topic: &'static str, field: &'static str, values: &[f64]) -> Result<(), InvalidSample> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(InvalidSample { topic, field, index, value: values[index] }),
        None => Ok(()),
    }
}

fn flag(b: bool) -> u8 {
    u8::from(b)
}

impl Sensors {
    pub fn from_reading(header: Header, r: &SensorReading) -> Self {
        Sensors {
            header,
            joint_angles: r.joint_angles,
            joint_rates: r.joint_rates,
            gyro: r.gyro.into(),
            accel: r.accel.into(),
            contacts: r.contacts.map(flag),
            // What the drives did is physics's to say, not the sensors'.
            drives_damping_ticks: 0,
        }
    }

    /// The reading, if every number in it is finite.
    pub fn to_reading(&self) -> Result<SensorReading, InvalidSample> {
        finite("Sensors", "joint_angles", &self.joint_angles)?;
        finite("Sensors", "joint_rates", &self.joint_rates)?;
        finite("Sensors", "gyro", &self.gyro)?;
        finite("Sensors", "accel", &self.accel)?;
        Ok(SensorReading {
            joint_angles: self.joint_angles,
            joint_rates: self.joint_rates,
            gyro: Vector3::from(self.gyro),
            accel: Vector3::from(self.accel),
            contacts: self.contacts.map(|c| c != 0),
        })
    }
}

impl Estimate {
    pub fn from_state(header: Header, s: &StateEstimate) -> Self {
        let q = s.attitude.coords;
        let (roll, pitch, yaw) = s.attitude.euler_angles();
        Estimate {
            header,
            attitude_xyzw: [q.x, q.y, q.z, q.w],
            roll_pitch_yaw: [roll, pitch, yaw],
            angular_rate: s.angular_rate.into(),
            body_velocity: s.velocity.into(),
            body_height: s.height,
            contacts: s.contacts.map(flag),
            ground_normal: s.ground_normal.into(),
            // Passed on from the Sensors sample by the estimator service.
            drives_damping_ticks: 0,
            // Stamped by the services as the sample goes along the chain.
            chain: ChainStamps::default(),
        }
    }

    /// The state, if every number is finite and the quaternion is not degenerate.
    pub fn to_state(&self) -> Result<StateEstimate, InvalidSample> {
        finite("Estimate", "attitude_xyzw", &self.attitude_xyzw)?;
        finite("Estimate", "angular_rate", &self.angular_rate)?;
        finite("Estimate", "body_velocity", &self.body_velocity)?;
        finite("Estimate", "body_height", &[self.body_height])?;
        finite("Estimate", "ground_normal", &self.ground_normal)?;
        let normal = Vector3::from(self.ground_normal);
        let [x, y, z, w] = self.attitude_xyzw;
        // Scaled by its largest component first: a finite quaternion whose norm would overflow
        // (1e200 components) is still a rotation, and must not become NaN.
        let scale = self.attitude_xyzw.iter().fold(0.0f64, |m, c| m.max(c.abs()));
        let q = nalgebra::Quaternion::new(w, x, y, z) / if scale > 0.0 { scale } else { 1.0 };
        let norm = q.norm() * scale;
        if norm < 1e-6 {
            return Err(InvalidSample { topic: "Estimate", field: "attitude_xyzw", index: 0, value: norm });
        }
        Ok(StateEstimate {
            attitude: UnitQuaternion::from_quaternion(q),
            angular_rate: Vector3::from(self.angular_rate),
            velocity: Vector3::from(self.body_velocity),
            height: self.body_height,
            contacts: self.contacts.map(|c| c != 0),
            ground_normal: normal.try_normalize(1e-9).unwrap_or_else(Vector3::z),
        })
    }
}

impl Setpoint {
    pub fn from_plan(header: Header, p: &Plan) -> Self {
        Setpoint {
            header,
            q_desired: p.q_desired,
            rate_desired: p.rate_desired,
            phase: p.phase,
            foot_targets: p.foot_targets.map(|v| v.into()),
            foot_landings: p.landings.map(|v| v.into()),
            posture_correction: p.correction,
            mode: if p.walking { Mode::Walk } else { Mode::Stand }.wire(),
            swing: p.swing.map(u8::from),
            torque_ff: p.torque_ff,
            chain: ChainStamps::default(),
            body_velocity: [p.velocity.vx, p.velocity.vy, p.velocity.yaw_rate],
            heading: p.heading,
            command_clamped: u8::from(p.clamped),
            command_stand: u8::from(p.command == crate::control::command::Request::Stand),
            command_source: match p.command_source {
                crate::control::command::CommandSource::Gait => 0,
                crate::control::command::CommandSource::Script => 1,
                crate::control::command::CommandSource::Live => 2,
                crate::control::command::CommandSource::Timeout => 3,
            },
            command_target: [p.command_target.vx, p.command_target.vy, p.command_target.yaw_rate],
            commands_applied: p.commands_applied,
        }
    }
}

impl Telemetry {
    /// The service name field from text (truncated to 16 bytes).
    pub fn service_name(name: &str) -> [u8; 16] {
        let mut out = [0u8; 16];
        for (o, b) in out.iter_mut().zip(name.bytes()) {
            *o = b;
        }
        out
    }
}

#[cfg(test)]
mod tests;
