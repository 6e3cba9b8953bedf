//! Velocity commands: what the body is asked to do, where it comes from, and how the planner
//! follows it.
//!
//! A command is a body velocity in the heading frame {G} (x forward, y left, SI: m/s and rad/s
//! about z) or a request to stand. It comes from a launch file's script (`[[command]]` tables,
//! applied at their simulation time, so a lockstep run stays deterministic) or live, from the
//! `quadvtc/velocity_command` topic (teleop, the network bridge); the newest wins. Before any
//! command the gait walks straight ahead at its own speed (`2S/T` for the trot): the paper's run.
//!
//! [`CommandFollower`] turns them into the velocity the gait steps with, each tick:
//! - a command beyond what the legs reach is scaled down as a whole until every leg's step fits
//!   ([`StepLimits`]), and counted;
//! - the velocity moves to a new command on a straight ramp over `ramp_s`, so step vectors, and
//!   the feet, never jump;
//! - a live command holds for `timeout_s`; after that the robot slows to a stand (a watchdog
//!   like the others, counted). A scripted command holds until the next one.

use crate::robot::LegId;
use nalgebra::Vector2;

/// A body velocity in the heading frame {G}: m/s forward (`vx`) and left (`vy`), rad/s about
/// the vertical (`yaw_rate`, counter-clockwise seen from above).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyVelocity {
    pub vx: f64,
    pub vy: f64,
    pub yaw_rate: f64,
}

impl BodyVelocity {
    pub const ZERO: BodyVelocity = BodyVelocity { vx: 0.0, vy: 0.0, yaw_rate: 0.0 };

    fn scaled(self, k: f64) -> BodyVelocity {
        BodyVelocity { vx: self.vx * k, vy: self.vy * k, yaw_rate: self.yaw_rate * k }
    }

    fn is_finite(&self) -> bool {
        self.vx.is_finite() && self.vy.is_finite() && self.yaw_rate.is_finite()
    }
}

/// What a command asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    /// Trot with this body velocity (zero: trot in place).
    Walk(BodyVelocity),
    /// Slow to a stop and stand on all four feet.
    Stand,
}

/// One `[[command]]` table of a launch file, SI (the file's `yaw_rate_dps` in rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScriptedCommand {
    /// Simulation time at which it applies, s.
    pub at: f64,
    pub request: Request,
}

/// A `[[command]]` table as the launch file writes it.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptedCommandFile {
    pub at_s: f64,
    #[serde(default)]
    pub vx_mps: f64,
    #[serde(default)]
    pub vy_mps: f64,
    #[serde(default)]
    pub yaw_rate_dps: f64,
    /// Stand (the velocities must then be left out or zero).
    #[serde(default)]
    pub stand: bool,
}

/// The script's commands in time order, each checked: the entry (from 0) and what is wrong.
pub fn check_script(entries: &[ScriptedCommandFile]) -> Result<Vec<ScriptedCommand>, String> {
    let mut out: Vec<ScriptedCommand> = Vec::with_capacity(entries.len());
    for (i, e) in entries.iter().enumerate() {
        let name = format!("command[{i}]");
        if !(e.at_s.is_finite() && e.at_s >= 0.0) {
            return Err(format!("{name}: at_s = {} is outside the allowed range [0, ∞) s", e.at_s));
        }
        if let Some(prev) = out.last() {
            if e.at_s < prev.at {
                return Err(format!(
                    "{name}: at_s = {} comes before the previous command's {} s (list them in time order)",
                    e.at_s, prev.at
                ));
            }
        }
        for (field, v, max) in
            [("vx_mps", e.vx_mps, 10.0), ("vy_mps", e.vy_mps, 10.0), ("yaw_rate_dps", e.yaw_rate_dps, 720.0)]
        {
            if !(v.is_finite() && v.abs() <= max) {
                return Err(format!("{name}: {field} = {v} is outside the allowed range [-{max}, {max}]"));
            }
        }
        let velocity = BodyVelocity { vx: e.vx_mps, vy: e.vy_mps, yaw_rate: e.yaw_rate_dps.to_radians() };
        if e.stand && velocity != BodyVelocity::ZERO {
            return Err(format!(
                "{name}: stand = true with a velocity ({}, {}, {} deg/s): a stand has none",
                e.vx_mps, e.vy_mps, e.yaw_rate_dps
            ));
        }
        out.push(ScriptedCommand {
            at: e.at_s,
            request: if e.stand { Request::Stand } else { Request::Walk(velocity) },
        });
    }
    Ok(out)
}

/// How commands are followed (`[command]` in the run configuration), SI.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandSettings {
    /// A live command holds this long, s; then the robot slows to a stand.
    pub timeout: f64,
    /// Time over which the velocity moves to a new command, s.
    pub ramp: f64,
    /// The longest step a leg may take, as a multiple of the gait's step length (the joint
    /// limits may allow less: see [`StepLimits`]).
    pub max_step_scale: f64,
}

/// What the legs allow: each step vector (the foot's travel relative to its hip over one
/// stance, in {G}) at most `max_step` long.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepLimits {
    /// m.
    pub max_step: f64,
    /// The gait's own step length `S`, m, and speed `S / stance time`, m/s.
    pub step_length: f64,
    pub nominal_speed: f64,
    /// Stance time, s.
    pub stance_time: f64,
    /// Nominal foot points relative to the body origin in {G}, m (the lever arms of a turn).
    pub feet: [Vector2<f64>; 4],
}

impl StepLimits {
    /// The step vector of `leg` for body velocity `v`, m in {G}: the stance foot moves back under
    /// the body by this much over one stance, `T_st·(v + ω × r)`. Written as `S·(v/v_S)` for the
    /// translation so that the gait's own speed gives exactly the gait's own step `(S, 0)`.
    pub fn step(&self, leg: LegId, v: &BodyVelocity) -> Vector2<f64> {
        let translation = if self.nominal_speed > 0.0 {
            Vector2::new(self.step_length * (v.vx / self.nominal_speed), self.step_length * (v.vy / self.nominal_speed))
        } else {
            Vector2::new(v.vx, v.vy) * self.stance_time
        };
        let r = self.feet[leg as usize];
        translation + Vector2::new(-r.y, r.x) * (v.yaw_rate * self.stance_time)
    }

    /// The longest of the four legs' steps for `v`, m.
    fn longest_step(&self, v: &BodyVelocity) -> f64 {
        LegId::ALL.iter().map(|&leg| self.step(leg, v).norm()).fold(0.0, f64::max)
    }

    /// `v` scaled down as a whole until every leg's step fits, and whether it had to be.
    pub fn clamp(&self, v: &BodyVelocity) -> (BodyVelocity, bool) {
        let longest = self.longest_step(v);
        if longest <= self.max_step * (1.0 + 1e-12) {
            (*v, false)
        } else if self.max_step <= 0.0 {
            (BodyVelocity::ZERO, true)
        } else {
            (v.scaled(self.max_step / longest), true)
        }
    }

    /// The longest step `v` asks for, as a multiple of what the legs reach (1 at the limit;
    /// infinite when nothing is in reach and `v` moves).
    pub fn over_reach(&self, v: &BodyVelocity) -> f64 {
        let longest = self.longest_step(v);
        if longest == 0.0 {
            0.0
        } else if self.max_step > 0.0 {
            longest / self.max_step
        } else {
            f64::INFINITY
        }
    }

    /// The fastest forward speed and yaw rate (alone) that fit, m/s and rad/s.
    pub fn fastest(&self) -> (f64, f64) {
        let unit = |v: BodyVelocity| self.longest_step(&v);
        let per = |v: BodyVelocity| if unit(v) > 0.0 { self.max_step / unit(v) } else { 0.0 };
        (per(BodyVelocity { vx: 1.0, ..BodyVelocity::ZERO }), per(BodyVelocity { yaw_rate: 1.0, ..BodyVelocity::ZERO }))
    }
}

/// Where the command in force came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandSource {
    /// None yet: the gait's own straight walk.
    Gait,
    Script,
    Live,
    /// A live command timed out.
    Timeout,
}

/// Something worth a line in the planner's log (and an event in the viewer).
#[derive(Debug, Clone, PartialEq)]
pub enum CommandEvent {
    /// A new command took effect.
    Applied { at: f64, source: CommandSource, request: Request },
    /// A command beyond the legs' reach, scaled down (once per command).
    Clamped { at: f64, asked: BodyVelocity, to: BodyVelocity },
    /// No live command for `timeout` s: slowing to a stand.
    TimedOut { at: f64 },
    /// A live command with a non-finite value, ignored.
    Invalid { at: f64 },
}

impl std::fmt::Display for CommandEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = |v: &BodyVelocity| {
            format!("vx {:.3} m/s, vy {:.3} m/s, yaw rate {:.1} deg/s", v.vx, v.vy, v.yaw_rate.to_degrees())
        };
        match self {
            CommandEvent::Applied { at, source, request: Request::Walk(w) } => {
                write!(f, "t = {at:.3} s: {source:?} command: walk at {}", v(w))
            }
            CommandEvent::Applied { at, source, request: Request::Stand } => {
                write!(f, "t = {at:.3} s: {source:?} command: stand")
            }
            CommandEvent::Clamped { at, asked, to } => {
                write!(f, "t = {at:.3} s: command {} is beyond what the legs reach; clamped to {}", v(asked), v(to))
            }
            CommandEvent::TimedOut { at } => {
                write!(f, "t = {at:.3} s: no live command within the timeout; slowing to a stand")
            }
            CommandEvent::Invalid { at } => write!(f, "t = {at:.3} s: a live command with a non-finite value, ignored"),
        }
    }
}

/// The follower's counters (in `planner.stats.json`), and what the commands asked of the body
/// over the run.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CommandStats {
    /// The commanded heading change (the integral of the yaw rate the gait stepped with), deg.
    pub commanded_heading_change_deg: f64,
    /// The commanded distance (the integral of the speed the gait stepped with), m.
    pub commanded_distance_m: f64,
    /// Commands that took effect (a live command repeated only keeps the one in force).
    pub applied: u64,
    pub scripted: u64,
    pub live: u64,
    /// Commands scaled down to what the legs reach.
    pub clamped: u64,
    /// Times a live command timed out.
    pub timeouts: u64,
    pub invalid: u64,
}

/// One tick's output of the follower.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Following {
    /// The velocity to step with this tick (ramped, within the limits).
    pub velocity: BodyVelocity,
    /// A stand is asked for and the velocity has come down to zero: stop at the next moment no
    /// foot is in the air.
    pub stand: bool,
    /// The command in force was scaled down to what the legs reach.
    pub clamped: bool,
}

/// See the module documentation.
#[derive(Debug, Clone)]
pub struct CommandFollower {
    settings: CommandSettings,
    limits: StepLimits,
    script: Vec<ScriptedCommand>,
    next_scripted: usize,
    /// The command in force and where it came from.
    request: Request,
    source: CommandSource,
    /// The velocity the command in force asks for, within the limits.
    target: BodyVelocity,
    clamped: bool,
    /// Simulation time by which the next live command must come, s.
    live_deadline: Option<f64>,
    velocity: BodyVelocity,
    /// Per-axis rate of the ramp under way, (m/s², m/s², rad/s²).
    ramp_rate: BodyVelocity,
    started: bool,
    stats: CommandStats,
    events: Vec<CommandEvent>,
}

impl CommandFollower {
    pub fn new(settings: CommandSettings, limits: StepLimits, script: Vec<ScriptedCommand>) -> Self {
        let walk = BodyVelocity { vx: limits.nominal_speed, ..BodyVelocity::ZERO };
        CommandFollower {
            settings,
            limits,
            script,
            next_scripted: 0,
            request: Request::Walk(walk),
            source: CommandSource::Gait,
            target: walk,
            clamped: false,
            live_deadline: None,
            velocity: walk,
            ramp_rate: BodyVelocity::ZERO,
            started: false,
            stats: CommandStats::default(),
            events: Vec::new(),
        }
    }

    pub fn limits(&self) -> &StepLimits {
        &self.limits
    }

    pub fn settings(&self) -> CommandSettings {
        self.settings
    }

    /// A live command received at simulation time `t` (s).
    pub fn live(&mut self, t: f64, request: Request) {
        if let Request::Walk(v) = request {
            if !v.is_finite() {
                self.stats.invalid += 1;
                self.events.push(CommandEvent::Invalid { at: t });
                return;
            }
        }
        self.stats.live += 1;
        self.live_deadline = Some(t + self.settings.timeout);
        // A repeat of the command in force (a teleop re-sends it) only keeps it alive.
        if self.source == CommandSource::Live && self.request == request {
            return;
        }
        self.apply(t, CommandSource::Live, request);
    }

    fn apply(&mut self, t: f64, source: CommandSource, request: Request) {
        self.request = request;
        self.source = source;
        self.stats.applied += 1;
        self.events.push(CommandEvent::Applied { at: t, source, request });
        let asked = match request {
            Request::Walk(v) => v,
            Request::Stand => BodyVelocity::ZERO,
        };
        let (target, clamped) = self.limits.clamp(&asked);
        if clamped {
            self.stats.clamped += 1;
            self.events.push(CommandEvent::Clamped { at: t, asked, to: target });
        }
        self.target = target;
        self.clamped = clamped;
        self.ramp_to_target();
    }

    /// Other step limits (a live change of the step length): the command in force is held to
    /// them, and the gait's own walk becomes the new step's speed, each reached by the ramp.
    pub fn set_limits(&mut self, limits: StepLimits) {
        self.limits = limits;
        if self.source == CommandSource::Gait {
            self.request = Request::Walk(BodyVelocity { vx: limits.nominal_speed, ..BodyVelocity::ZERO });
        }
        let asked = match self.request {
            Request::Walk(v) => v,
            Request::Stand => BodyVelocity::ZERO,
        };
        (self.target, self.clamped) = self.limits.clamp(&asked);
        self.ramp_to_target();
    }

    fn ramp_to_target(&mut self) {
        let target = self.target;
        if !self.started {
            // The run's first command: the gait starts with it, no ramp.
            self.velocity = target;
            return;
        }
        let rate = |from: f64, to: f64| {
            if self.settings.ramp > 0.0 {
                (to - from).abs() / self.settings.ramp
            } else {
                f64::INFINITY
            }
        };
        self.ramp_rate = BodyVelocity {
            vx: rate(self.velocity.vx, target.vx),
            vy: rate(self.velocity.vy, target.vy),
            yaw_rate: rate(self.velocity.yaw_rate, target.yaw_rate),
        };
    }

    /// The velocity for the tick at simulation time `t` (s), `dt` after the previous one.
    pub fn step(&mut self, t: f64, dt: f64) -> Following {
        while let Some(s) = self.script.get(self.next_scripted).copied() {
            if s.at > t + 1e-9 {
                break;
            }
            self.next_scripted += 1;
            self.stats.scripted += 1;
            self.live_deadline = None;
            self.apply(t, CommandSource::Script, s.request);
        }
        if let Some(deadline) = self.live_deadline {
            if t > deadline {
                self.live_deadline = None;
                self.stats.timeouts += 1;
                self.events.push(CommandEvent::TimedOut { at: t });
                self.apply(t, CommandSource::Timeout, Request::Stand);
            }
        }
        if self.started {
            let toward = |v: f64, to: f64, rate: f64| {
                if (to - v).abs() <= rate * dt {
                    to
                } else {
                    v + (to - v).signum() * rate * dt
                }
            };
            self.velocity = BodyVelocity {
                vx: toward(self.velocity.vx, self.target.vx, self.ramp_rate.vx),
                vy: toward(self.velocity.vy, self.target.vy, self.ramp_rate.vy),
                yaw_rate: toward(self.velocity.yaw_rate, self.target.yaw_rate, self.ramp_rate.yaw_rate),
            };
        }
        self.started = true;
        Following {
            velocity: self.velocity,
            stand: self.request == Request::Stand && self.velocity == BodyVelocity::ZERO,
            clamped: self.clamped,
        }
    }

    /// Count `dt` s of the gait stepping with `v` in what the commands asked for.
    pub fn stepped(&mut self, v: &BodyVelocity, dt: f64) {
        self.stats.commanded_heading_change_deg += (v.yaw_rate * dt).to_degrees();
        self.stats.commanded_distance_m += v.vx.hypot(v.vy) * dt;
    }

    /// The velocity the command in force asks, within the legs' reach (zero for a stand).
    pub fn target(&self) -> BodyVelocity {
        self.target
    }

    /// The command in force and where it came from.
    pub fn request(&self) -> (Request, CommandSource) {
        (self.request, self.source)
    }

    pub fn stats(&self) -> &CommandStats {
        &self.stats
    }

    /// The events since the last call, oldest first.
    pub fn drain_events(&mut self) -> std::vec::Drain<'_, CommandEvent> {
        self.events.drain(..)
    }
}

#[cfg(test)]
mod tests;
