//! The drives: what the joints apply each physics step, given the Commands that came.
//!
//! A Command's finite torques are taken and held until the next one (the newest wins). A `SAFE`
//! Command is carried out by the drives themselves: damping on their own encoders' rates, not
//! with the torques the controller computed from what it saw (those may be stale: a frozen sensor
//! board). Real time only: `watchdog_ticks` steps without the Command of their own tick (the
//! controller is dead or stuck) and the drives damp as well, until commands come again. Every
//! step the drives count how many steps in a row they have damped instead of tracking; physics
//! reports it in Sensors (`drives_damping_ticks`).

use crate::config::Config;
use crate::data::messages::{Command, Mode};
use crate::paper::vtc::{safe_damping_torque, JOINT_COUNT};
use crate::robot::RobotModel;

/// Something worth a line in the physics log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DrivesEvent {
    /// `ticks` steps without a command: the drives damp on their own.
    Watchdog { tick: u64, ticks: u64 },
    /// A command for its own tick again after the watchdog.
    CommandsAgain { tick: u64 },
}

impl std::fmt::Display for DrivesEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DrivesEvent::Watchdog { tick, ticks } => {
                write!(f, "tick {tick}: no command for {ticks} ticks; safe damping")
            }
            DrivesEvent::CommandsAgain { tick } => write!(f, "tick {tick}: commands again"),
        }
    }
}

/// The drives' counters (in `physics.stats.json`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct DrivesStats {
    /// Steps damped by the watchdog.
    pub safe_ticks: u64,
    /// Times the watchdog started damping.
    pub safe_episodes: u64,
    /// The slowest watchdog reaction, in steps without a command.
    pub safe_reaction_ticks: Option<u64>,
    /// Steps damped because the Command said `SAFE`.
    pub drive_damping_ticks: u64,
    /// Joint-steps whose torque was at the joint's effort limit (the simulator's: the URDF's
    /// times `physics.effort_scale`), by role over the four legs: side swing, hip, knee.
    #[serde(default)]
    pub saturated_joint_ticks: [u64; 3],
    /// Steps the drives gave torques for.
    #[serde(default)]
    pub drive_ticks: u64,
}

impl DrivesStats {
    /// The share of joint-steps at the effort limit, by role (side swing, hip, knee), 0–1.
    pub fn saturation_share(&self) -> [f64; 3] {
        self.saturated_joint_ticks.map(|n| {
            if self.drive_ticks == 0 {
                0.0
            } else {
                n as f64 / (4 * self.drive_ticks) as f64
            }
        })
    }
}

/// See the module documentation.
#[derive(Debug, Clone)]
pub struct Drives {
    /// N·m·s/rad and N·m per joint.
    safe_kd: [f64; JOINT_COUNT],
    effort: [f64; JOINT_COUNT],
    /// The simulator's effort limits (N·m): a torque at one is saturated.
    simulated_effort: [f64; JOINT_COUNT],
    watchdog_ticks: u64,
    /// Torques held from the newest command (N·m), and its mode.
    torques: [f64; JOINT_COUNT],
    applied_mode: Mode,
    ticks_without_command: u64,
    in_safe_mode: bool,
    damped_in_a_row: u32,
    stats: DrivesStats,
}

impl Drives {
    pub fn new(config: &Config, robot: &RobotModel) -> Self {
        Drives {
            safe_kd: std::array::from_fn(|i| config.safe_kd[i % 3]),
            effort: std::array::from_fn(|i| robot.legs[i / 3].effort_limit[i % 3]),
            simulated_effort: std::array::from_fn(|i| {
                robot.legs[i / 3].effort_limit[i % 3] * config.physics.effort_scale
            }),
            watchdog_ticks: u64::from(config.watchdog_ticks),
            torques: [0.0; JOINT_COUNT],
            applied_mode: Mode::Stand,
            ticks_without_command: 0,
            in_safe_mode: false,
            damped_in_a_row: 0,
            stats: DrivesStats::default(),
        }
    }

    /// A Command arrived (for this step or a late one for an earlier step): its torques are held
    /// if every one is finite.
    pub fn command(&mut self, command: &Command) {
        if command.torques.iter().all(|t| t.is_finite()) {
            self.torques = command.torques;
            self.applied_mode = Mode::from_wire(command.mode);
        }
    }

    /// The torques of step `tick` (N·m), given whether its own Command came and the joints'
    /// rates (rad/s); with the watchdog (real time) or without (lockstep: every step waits for its
    /// command).
    pub fn torques(
        &mut self,
        tick: u64,
        answered: bool,
        joint_rates: &[f64; JOINT_COUNT],
        watchdog: bool,
    ) -> ([f64; JOINT_COUNT], Option<DrivesEvent>) {
        let mut event = None;
        if answered {
            self.ticks_without_command = 0;
            if std::mem::take(&mut self.in_safe_mode) {
                event = Some(DrivesEvent::CommandsAgain { tick });
            }
        } else {
            self.ticks_without_command += 1;
        }
        if watchdog && self.ticks_without_command >= self.watchdog_ticks {
            if !self.in_safe_mode {
                self.in_safe_mode = true;
                self.stats.safe_episodes += 1;
                self.stats.safe_reaction_ticks =
                    Some(self.stats.safe_reaction_ticks.unwrap_or(0).max(self.ticks_without_command));
                event = Some(DrivesEvent::Watchdog { tick, ticks: self.ticks_without_command });
            }
            self.stats.safe_ticks += 1;
            self.damp(joint_rates);
        } else if self.applied_mode == Mode::Safe {
            self.stats.drive_damping_ticks += 1;
            self.damp(joint_rates);
        } else {
            self.damped_in_a_row = 0;
        }
        self.stats.drive_ticks += 1;
        for (k, (tau, limit)) in self.torques.iter().zip(&self.simulated_effort).enumerate() {
            if tau.abs() >= *limit {
                self.stats.saturated_joint_ticks[k % 3] += 1;
            }
        }
        (self.torques, event)
    }

    fn damp(&mut self, joint_rates: &[f64; JOINT_COUNT]) {
        self.damped_in_a_row = self.damped_in_a_row.saturating_add(1);
        self.torques = safe_damping_torque(&self.safe_kd, &self.effort, joint_rates);
    }

    /// Steps in a row, up to the last one, on which the drives damped instead of tracking.
    pub fn damped_in_a_row(&self) -> u32 {
        self.damped_in_a_row
    }

    /// Steps in a row without the Command of their own tick.
    pub fn ticks_without_command(&self) -> u64 {
        self.ticks_without_command
    }

    pub fn stats(&self) -> &DrivesStats {
        &self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn drives() -> (Drives, Config) {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        let config = Config::load(&root.join("assets/quadvtc.toml")).unwrap();
        let robot = RobotModel::from_urdf_file(&config.urdf).unwrap();
        (Drives::new(&config, &robot), config)
    }

    fn command(torque: f64, mode: u32) -> Command {
        Command { torques: [torque; 12], mode, ..Default::default() }
    }

    const STILL: [f64; 12] = [0.0; 12];

    #[test]
    fn a_command_is_held_until_the_next_and_a_non_finite_one_is_ignored() {
        let (mut d, _) = drives();
        d.command(&command(2.0, Mode::Walk.wire()));
        assert_eq!(d.torques(0, true, &STILL, true).0, [2.0; 12]);
        let mut bad = command(5.0, Mode::Walk.wire());
        bad.torques[4] = f64::NAN;
        d.command(&bad);
        assert_eq!(d.torques(1, true, &STILL, true).0, [2.0; 12]);
        assert_eq!(d.torques(2, false, &STILL, true).0, [2.0; 12], "one step without a command holds the last");
    }

    #[test]
    fn torques_at_the_effort_limit_are_counted_by_role() {
        let (mut d, _) = drives();
        let limit = d.simulated_effort;
        let mut c = command(0.0, Mode::Walk.wire());
        c.torques[2] = limit[2]; // lf knee, at its limit
        c.torques[4] = -2.0 * limit[4]; // rf hip, past it (the simulator clamps)
        c.torques[6] = 0.999 * limit[6]; // lh side swing, inside
        d.command(&c);
        d.torques(0, true, &STILL, true);
        d.torques(1, true, &STILL, true);
        assert_eq!((d.stats().saturated_joint_ticks, d.stats().drive_ticks), ([0, 2, 2], 2));
        assert_eq!(d.stats().saturation_share(), [0.0, 0.25, 0.25]);
    }

    #[test]
    fn a_safe_command_is_damped_on_the_drives_own_rates() {
        let (mut d, config) = drives();
        d.command(&command(7.0, Mode::Safe.wire()));
        let rates = [0.5; 12];
        let (tau, _) = d.torques(0, true, &rates, false);
        for (i, t) in tau.iter().enumerate() {
            assert!((t + config.safe_kd[i % 3] * 0.5).abs() < 1e-12);
        }
        assert_eq!((d.damped_in_a_row(), d.stats().drive_damping_ticks), (1, 1));
        d.command(&command(1.0, Mode::Walk.wire()));
        d.torques(1, true, &rates, false);
        assert_eq!(d.damped_in_a_row(), 0);
    }

    #[test]
    fn the_watchdog_damps_after_its_ticks_without_a_command_and_lets_go_when_they_come() {
        let (mut d, config) = drives();
        d.command(&command(3.0, Mode::Walk.wire()));
        d.torques(0, true, &STILL, true);
        let n = u64::from(config.watchdog_ticks);
        let mut events = Vec::new();
        for tick in 1..=n {
            events.push(d.torques(tick, false, &[1.0; 12], true).1);
        }
        assert_eq!(events.last(), Some(&Some(DrivesEvent::Watchdog { tick: n, ticks: n })));
        assert!(events[..events.len() - 1].iter().all(|e| e.is_none()));
        assert_eq!((d.stats().safe_episodes, d.stats().safe_reaction_ticks, d.damped_in_a_row()), (1, Some(n), 1));
        d.command(&command(3.0, Mode::Walk.wire()));
        assert_eq!(d.torques(n + 1, true, &STILL, true), ([3.0; 12], Some(DrivesEvent::CommandsAgain { tick: n + 1 })));
    }

    #[test]
    fn lockstep_has_no_watchdog() {
        let (mut d, _) = drives();
        d.command(&command(3.0, Mode::Walk.wire()));
        for tick in 0..10 {
            assert_eq!(d.torques(tick, false, &STILL, false), ([3.0; 12], None));
        }
    }
}
