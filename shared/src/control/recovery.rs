//! When the gait must begin again from a stand.
//!
//! The planner sees the rest of the stack through two streams: the estimates it plans from and
//! the commands the controller sends (their `mode`). The robot was out of tracking control when
//! the controller answered in safe mode (its own inputs went stale, or a torque was not finite),
//! when no command came at all (the controller died; physics damps the joints itself), when the
//! drives damped on their own because the commands came too late (a starved controller that
//! believes it tracks; physics reports it in Sensors, the estimator passes it on), or when no
//! estimate came (the estimator died or stalled; the controller's watchdog then damps).
//!
//! A blip of a few ticks (a process descheduled for a millisecond or two on a loaded machine)
//! barely moves the body, and the gait goes on. An outage of [`RESTART_AFTER_TICKS`] or more
//! leaves a body that sagged under damping, mid-stride: the planner holds the start-up stand until
//! commands are tracking again, then the gait starts again from its origin — the stand for the
//! start-up time, then the trot from its first phase.

use crate::data::messages::Mode;

/// Ticks out of tracking control (50 ms at 1 kHz) after which the gait starts again from a
/// stand rather than carrying on mid-stride.
pub const RESTART_AFTER_TICKS: u64 = 50;

/// What the planner should do this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GaitAction {
    /// Go on with the current gait.
    Continue,
    /// Hold the stand: the stack is not (yet) tracking again.
    HoldStand,
}

/// Watches estimate ticks and command modes; see the module documentation.
#[derive(Debug, Clone, Default)]
pub struct GaitSupervisor {
    last_estimate: Option<(u64, u64)>,
    last_command_seq: Option<u64>,
    /// The newest tick answered by a tracking (not safe-mode) command.
    last_tracked: Option<u64>,
    /// A peer started afresh (its sequence numbers began again at 0).
    peer_restarted: bool,
    /// The tick at which the stand began to be held.
    hold_since: Option<u64>,
    /// Times the gait was restarted from a stand.
    pub restarts: u64,
}

impl GaitSupervisor {
    pub fn new() -> Self {
        Self::default()
    }

    /// A command seen from the controller: its sequence number, the tick it answers, its mode.
    pub fn command(&mut self, seq: u64, tick: u64, command_mode: Mode) {
        if self.last_command_seq.is_some_and(|last| seq < last) {
            self.peer_restarted = true;
        }
        self.last_command_seq = Some(seq);
        if command_mode != Mode::Safe && self.last_tracked.is_none_or(|t| tick > t) {
            self.last_tracked = Some(tick);
        }
    }

    /// Called once per estimate (its sequence number and tick, and the drives' report of how many
    /// steps they have been damping on their own, passed on from Sensors), before planning for
    /// the tick.
    pub fn estimate(&mut self, seq: u64, tick: u64, drives_damping_ticks: u32) -> GaitAction {
        let (estimates_missing, estimator_restarted) = match self.last_estimate {
            Some((last_seq, last_tick)) => (tick.saturating_sub(last_tick + 1), seq < last_seq),
            None => (0, false),
        };
        self.last_estimate = Some((seq, tick));
        // The command answering tick k − 1 is the newest one can have while planning tick k;
        // before the first tracking command there is nothing to recover from.
        let untracked = self.last_tracked.map_or(0, |t| tick.saturating_sub(t + 1));
        // Commands that reach the drives too late are not applied: the drives damp while the
        // controller's answers still say "tracking".
        let drives_out = u64::from(drives_damping_ticks) >= RESTART_AFTER_TICKS;
        let outage = estimates_missing >= RESTART_AFTER_TICKS || untracked >= RESTART_AFTER_TICKS || drives_out;
        if outage || estimator_restarted || std::mem::take(&mut self.peer_restarted) {
            if self.hold_since.is_none() {
                self.restarts += 1;
            }
            self.hold_since = Some(tick);
            return GaitAction::HoldStand;
        }
        match self.hold_since {
            // Released once the controller tracks the stand planned since the hold began and the
            // drives apply its commands.
            Some(since) if self.last_tracked.is_none_or(|t| t < since) || drives_damping_ticks > 0 => {
                GaitAction::HoldStand
            }
            _ => {
                self.hold_since = None;
                GaitAction::Continue
            }
        }
    }

    /// Whether the stand is being held.
    pub fn holding(&self) -> bool {
        self.hold_since.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    const N: u64 = RESTART_AFTER_TICKS;

    #[test]
    fn a_healthy_stack_never_holds() {
        let mut s = GaitSupervisor::new();
        assert_eq!(s.estimate(0, 0, 0), GaitAction::Continue, "no command yet at start-up");
        for tick in 1..1000 {
            s.command(tick - 1, tick - 1, Mode::Walk);
            assert_eq!(s.estimate(tick, tick, 0), GaitAction::Continue);
        }
        assert_eq!(s.restarts, 0);
    }

    #[test]
    fn a_blip_of_safe_mode_does_not_restart_the_gait() {
        let mut s = GaitSupervisor::new();
        s.command(9, 9, Mode::Walk);
        for tick in 10..10 + N {
            assert_eq!(s.estimate(tick, tick, 0), GaitAction::Continue, "tick {tick}");
            s.command(tick, tick, Mode::Safe);
        }
        s.command(10 + N, 10 + N, Mode::Walk);
        assert_eq!(s.estimate(11 + N, 11 + N, 0), GaitAction::Continue);
        assert_eq!(s.restarts, 0);
    }

    #[test]
    fn a_long_safe_mode_holds_the_stand_until_tracking_resumes() {
        let mut s = GaitSupervisor::new();
        s.command(9, 9, Mode::Walk);
        let mut first_hold = None;
        for tick in 10..200 {
            if s.estimate(tick, tick, 0) == GaitAction::HoldStand && first_hold.is_none() {
                first_hold = Some(tick);
            }
            s.command(tick, tick, Mode::Safe);
        }
        assert_eq!(first_hold, Some(10 + N), "{N} ticks untracked (10 .. 10 + N − 1)");
        assert!(s.holding());
        assert_eq!(s.estimate(200, 200, 0), GaitAction::HoldStand);
        s.command(200, 200, Mode::Stand);
        assert_eq!(s.estimate(201, 201, 0), GaitAction::Continue, "the stand is tracked: the gait begins again");
        assert_eq!(s.restarts, 1, "one episode, one restart");
    }

    #[test]
    fn a_silent_controller_holds_the_stand() {
        let mut s = GaitSupervisor::new();
        s.command(99, 99, Mode::Walk);
        for tick in 100..100 + N {
            assert_eq!(s.estimate(tick, tick, 0), GaitAction::Continue, "tick {tick}");
        }
        assert_eq!(
            s.estimate(100 + N, 100 + N, 0),
            GaitAction::HoldStand,
            "the answers to 100 .. 100 + N − 1 never came"
        );
        s.command(100 + N, 100 + N, Mode::Stand);
        assert_eq!(s.estimate(101 + N, 101 + N, 0), GaitAction::Continue);
    }

    #[test]
    fn a_gap_in_the_estimates_restarts_the_gait() {
        let mut s = GaitSupervisor::new();
        s.command(9, 9, Mode::Walk);
        assert_eq!(s.estimate(10, 10, 0), GaitAction::Continue);
        s.command(10, 10, Mode::Walk);
        // The estimator was gone for 300 ticks; the controller damped all the while.
        for tick in 11..311 {
            s.command(tick, tick, Mode::Safe);
        }
        assert_eq!(s.estimate(311, 311, 0), GaitAction::HoldStand);
        s.command(311, 311, Mode::Stand);
        assert_eq!(s.estimate(312, 312, 0), GaitAction::Continue);
        assert_eq!(s.restarts, 1);
    }

    #[test]
    fn a_restarted_controller_restarts_the_gait_from_a_stand() {
        let mut s = GaitSupervisor::new();
        for tick in 0..100 {
            assert_eq!(s.estimate(tick, tick, 0), GaitAction::Continue);
            s.command(tick, tick, Mode::Walk);
        }
        // Killed and started again within a few ticks: its sequence numbers begin at 0.
        s.command(0, 104, Mode::Walk);
        assert_eq!(s.estimate(105, 105, 0), GaitAction::HoldStand);
        assert_eq!(s.estimate(106, 106, 0), GaitAction::HoldStand, "until the new controller tracks the stand");
        s.command(1, 106, Mode::Stand);
        assert_eq!(s.estimate(107, 107, 0), GaitAction::Continue);
        assert_eq!(s.restarts, 1);
    }

    #[test]
    fn a_restarted_estimator_restarts_the_gait_from_a_stand() {
        let mut s = GaitSupervisor::new();
        for tick in 0..100 {
            s.estimate(tick, tick, 0);
            s.command(tick, tick, Mode::Walk);
        }
        assert_eq!(s.estimate(0, 120, 0), GaitAction::HoldStand);
        s.command(120, 120, Mode::Stand);
        assert_eq!(s.estimate(1, 121, 0), GaitAction::Continue);
    }

    #[test]
    fn a_long_outage_at_the_drives_holds_the_stand_though_the_commands_say_tracking() {
        let mut s = GaitSupervisor::new();
        for tick in 0..100 {
            assert_eq!(s.estimate(tick, tick, 0), GaitAction::Continue);
            s.command(tick, tick, Mode::Walk);
        }
        // The drives damp from tick 100 on; the controller's late answers still say WALK.
        let mut first_hold = None;
        for tick in 100..400 {
            let damping = (tick - 100) as u32;
            if s.estimate(tick, tick, damping) == GaitAction::HoldStand && first_hold.is_none() {
                first_hold = Some(tick);
            }
            s.command(tick, tick, Mode::Walk);
        }
        assert_eq!(first_hold, Some(100 + N));
        assert_eq!(s.estimate(400, 400, N as u32 - 1), GaitAction::HoldStand, "the outage went on to tick 399");
        s.command(400, 400, Mode::Stand);
        assert_eq!(s.estimate(401, 401, 0), GaitAction::Continue, "the drives took the stand: the gait begins again");
        assert_eq!(s.restarts, 1);
    }

    #[test]
    fn an_old_command_does_not_replace_a_newer_one() {
        let mut s = GaitSupervisor::new();
        s.command(1, 100, Mode::Walk);
        s.command(2, 5, Mode::Walk);
        assert_eq!(s.estimate(101, 101, 0), GaitAction::Continue);
    }
}
