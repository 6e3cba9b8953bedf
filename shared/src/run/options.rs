//! The choices a run is started with, typed once: the clock, the control law, the viewer's sink
//! and each process's role. Launch files, the command line and the services parse them here, so
//! a bad value gets the same message everywhere (it names the allowed values).

use std::fmt;
use std::str::FromStr;

/// Parses any of these from a string in a launch file (TOML) with the `FromStr` message.
macro_rules! deserialize_from_str {
    ($t:ty) => {
        impl<'de> serde::Deserialize<'de> for $t {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let text = String::deserialize(d)?;
                text.parse().map_err(serde::de::Error::custom)
            }
        }
        impl serde::Serialize for $t {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.collect_str(self)
            }
        }
    };
}

/// Which clock drives a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    /// Physics waits for the command answering each tick: deterministic, as fast as it goes.
    Lockstep,
    /// Physics steps on wall-clock deadlines, one per control period, with the newest command.
    Realtime,
}

impl FromStr for Clock {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "lockstep" => Ok(Clock::Lockstep),
            "realtime" => Ok(Clock::Realtime),
            other => Err(format!("'{other}' is not one of lockstep, realtime")),
        }
    }
}

impl fmt::Display for Clock {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Clock::Lockstep => "lockstep",
            Clock::Realtime => "realtime",
        })
    }
}

deserialize_from_str!(Clock);

/// How a lockstep chain hands each tick from one process to the next (docs/engines.md, "The
/// doorbell"). Real time always waits on WaitSets (its deadlines need their timer).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Handoff {
    /// A semaphore event, waited on alone: a futex wake per hand-off.
    #[default]
    Doorbell,
    /// The topic's own event on a WaitSet (a Unix datagram socket and epoll), as real time.
    WaitSet,
}

impl FromStr for Handoff {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "doorbell" => Ok(Handoff::Doorbell),
            "waitset" => Ok(Handoff::WaitSet),
            other => Err(format!("'{other}' is not one of doorbell, waitset")),
        }
    }
}

impl fmt::Display for Handoff {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Handoff::Doorbell => "doorbell",
            Handoff::WaitSet => "waitset",
        })
    }
}

/// Which control law a run uses: one of [`crate::control::laws::LAWS`], by name.
#[derive(Clone, Copy)]
pub struct ControllerKind(&'static crate::control::laws::LawSpec);

impl ControllerKind {
    /// Virtual torque control (eq. 32–34) with posture feedback and q̇_d feed-forward.
    pub const VTC: ControllerKind = ControllerKind(&crate::control::laws::vtc::SPEC);
    /// The open-loop baseline: a servo position loop on the nominal posture, no feed-forward.
    pub const OLC: ControllerKind = ControllerKind(&crate::control::laws::olc::SPEC);

    pub fn name(self) -> &'static str {
        self.0.name
    }

    /// The law, as [`crate::control::laws::LAWS`] lists it.
    pub fn law(self) -> &'static crate::control::laws::LawSpec {
        self.0
    }
}

impl PartialEq for ControllerKind {
    fn eq(&self, other: &Self) -> bool {
        self.0.name == other.0.name
    }
}

impl Eq for ControllerKind {}

impl fmt::Debug for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.0.name)
    }
}

impl FromStr for ControllerKind {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let laws = crate::control::laws::LAWS;
        match laws.iter().find(|l| l.name == text) {
            Some(law) => Ok(ControllerKind(law)),
            None => {
                Err(format!("'{text}' is not one of {}", laws.iter().map(|l| l.name).collect::<Vec<_>>().join(", ")))
            }
        }
    }
}

impl fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.0.name)
    }
}

deserialize_from_str!(ControllerKind);

/// Where the viewer sends its rerun stream.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ViewerMode {
    /// `run.rrd` (in 30-s files) in the run directory.
    Save,
    /// A rerun viewer of its own (`rerun` on PATH).
    Spawn,
    /// A running rerun viewer at this gRPC URL (`connect=URL`).
    Connect(String),
    /// No viewer process.
    None,
}

impl FromStr for ViewerMode {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "save" => Ok(ViewerMode::Save),
            "spawn" => Ok(ViewerMode::Spawn),
            "none" => Ok(ViewerMode::None),
            other => match other.strip_prefix("connect=") {
                Some(url) if !url.is_empty() => Ok(ViewerMode::Connect(url.to_string())),
                _ => Err(format!("'{other}' is not one of save, spawn, connect=URL, none")),
            },
        }
    }
}

impl fmt::Display for ViewerMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ViewerMode::Save => f.write_str("save"),
            ViewerMode::Spawn => f.write_str("spawn"),
            ViewerMode::Connect(url) => write!(f, "connect={url}"),
            ViewerMode::None => f.write_str("none"),
        }
    }
}

deserialize_from_str!(ViewerMode);

/// What a process of the stack is; also its iceoryx2 node name and its files' names
/// (`controller.log`, `controller.stats.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    Physics,
    Estimator,
    Planner,
    Controller,
    Viewer,
    /// The network bridge (zenoh), optional.
    Bridge,
}

impl Role {
    pub const ALL: [Role; 6] =
        [Role::Physics, Role::Estimator, Role::Planner, Role::Controller, Role::Viewer, Role::Bridge];
    /// The four processes of the control loop, upstream first.
    pub const CONTROL: [Role; 4] = [Role::Physics, Role::Estimator, Role::Planner, Role::Controller];

    pub fn name(self) -> &'static str {
        match self {
            Role::Physics => "physics",
            Role::Estimator => "estimator",
            Role::Planner => "planner",
            Role::Controller => "controller",
            Role::Viewer => "viewer",
            Role::Bridge => "bridge",
        }
    }

    /// Whether the launcher may start it again after it died: not physics (it owns the
    /// simulated world) nor the viewer (its recording).
    pub fn restartable(self) -> bool {
        matches!(self, Role::Estimator | Role::Planner | Role::Controller)
    }
}

impl FromStr for Role {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        Role::ALL
            .into_iter()
            .find(|r| r.name() == text)
            .ok_or_else(|| format!("'{text}' is not one of {}", Role::ALL.map(Role::name).join(", ")))
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

deserialize_from_str!(Role);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_choice_reads_back_what_it_prints_and_names_the_allowed_values() {
        for c in [Clock::Lockstep, Clock::Realtime] {
            assert_eq!(c.to_string().parse::<Clock>(), Ok(c));
        }
        for k in [ControllerKind::VTC, ControllerKind::OLC] {
            assert_eq!(k.to_string().parse::<ControllerKind>(), Ok(k));
        }
        for v in [
            ViewerMode::Save,
            ViewerMode::Spawn,
            ViewerMode::None,
            ViewerMode::Connect("rerun+http://h:9876/proxy".into()),
        ] {
            assert_eq!(v.to_string().parse::<ViewerMode>(), Ok(v.clone()));
        }
        for r in Role::ALL {
            assert_eq!(r.to_string().parse::<Role>(), Ok(r));
        }
        assert_eq!("fast".parse::<Clock>().unwrap_err(), "'fast' is not one of lockstep, realtime");
        assert_eq!("pid".parse::<ControllerKind>().unwrap_err(), "'pid' is not one of vtc, olc");
        assert_eq!(
            "connect=".parse::<ViewerMode>().unwrap_err(),
            "'connect=' is not one of save, spawn, connect=URL, none"
        );
        assert_eq!(
            "imu".parse::<Role>().unwrap_err(),
            "'imu' is not one of physics, estimator, planner, controller, viewer, bridge"
        );
    }

    #[test]
    fn a_launch_file_value_is_parsed_by_the_same_rules() {
        let e = toml::from_str::<std::collections::BTreeMap<String, Clock>>("clock = \"fast\"").err().unwrap();
        assert!(e.message().contains("'fast' is not one of lockstep, realtime"), "{e}");
    }
}
