//! Pushes on the trunk: scripted ones at given times, and random ones every interval, as
//! legged_gym pushes its robots (a change of the trunk's horizontal velocity drawn uniformly in
//! ±max per axis, every `push_interval_s`).
//!
//! A push is a change of the whole robot's velocity (every link moves Δv faster, the joints'
//! rates unchanged), applied at the start of one tick's physics step; an impulse (N·s) is the
//! same change with Δv = impulse / the simulated robot's mass. Either is given in the world
//! frame {W} or in the heading frame (x along the body's yaw, z up), turned into {W} with the
//! body's true yaw at its tick. Both are resolved to ticks before the run starts, so a run with
//! pushes is as deterministic as one without.

use crate::paper::rng::SplitMix64;

/// The frame a push's vector is given in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PushFrame {
    /// {W}.
    World,
    /// x along the body's heading (its yaw), y to its left, z up.
    Heading,
}

/// What a push is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PushAmount {
    /// A change of velocity, m/s.
    Velocity([f64; 3]),
    /// An impulse, N·s.
    Impulse([f64; 3]),
}

/// One push.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    /// Simulated time, s.
    pub at: f64,
    pub amount: PushAmount,
    pub frame: PushFrame,
}

impl Push {
    /// The velocity change in {W}, m/s, on a robot of `mass` kg whose body's heading is `yaw`
    /// (rad, about {W}'s z).
    pub fn world_dv(&self, yaw: f64, mass: f64) -> [f64; 3] {
        let [x, y, z] = match self.amount {
            PushAmount::Velocity(v) => v,
            PushAmount::Impulse(j) => j.map(|j| j / mass),
        };
        match self.frame {
            PushFrame::World => [x, y, z],
            PushFrame::Heading => [x * yaw.cos() - y * yaw.sin(), x * yaw.sin() + y * yaw.cos(), z],
        }
    }
}

/// Random pushes: from `start` (s) on, one every `interval` (s), each axis of the horizontal Δv
/// uniform in ±`max_dv` (m/s), in {W}, drawn from `seed`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RandomPushes {
    pub start: f64,
    pub interval: f64,
    pub max_dv: f64,
    pub seed: u64,
}

/// A push at its tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduledPush {
    pub tick: u64,
    pub push: Push,
}

/// Every push of a run of `duration` s at step `dt` s, in tick order (scripted and random
/// together; at one tick, the scripted first).
pub fn schedule(scripted: &[Push], random: Option<RandomPushes>, duration: f64, dt: f64) -> Vec<ScheduledPush> {
    let tick_of = |t: f64| (t / dt).round() as u64;
    let mut all: Vec<ScheduledPush> =
        scripted.iter().map(|p| ScheduledPush { tick: tick_of(p.at), push: *p }).collect();
    if let Some(r) = random {
        let mut rng = SplitMix64::new(r.seed);
        let mut at = r.start;
        while at < duration {
            let dv = [rng.uniform(-r.max_dv, r.max_dv), rng.uniform(-r.max_dv, r.max_dv), 0.0];
            all.push(ScheduledPush {
                tick: tick_of(at),
                push: Push { at, amount: PushAmount::Velocity(dv), frame: PushFrame::World },
            });
            at += r.interval;
        }
    }
    all.sort_by_key(|p| p.tick);
    all
}

/// A payload fixed to the trunk: its mass (kg) and where it sits in the body frame (m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Payload {
    pub mass: f64,
    pub offset: [f64; 3],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripted_and_random_pushes_fall_on_their_ticks_in_order_from_the_seed() {
        let scripted = [Push { at: 2.5, amount: PushAmount::Velocity([0.0, 0.3, 0.0]), frame: PushFrame::Heading }];
        let random = RandomPushes { start: 1.0, interval: 1.0, max_dv: 0.5, seed: 3 };
        let s = schedule(&scripted, Some(random), 4.0, 0.001);
        let ticks: Vec<u64> = s.iter().map(|p| p.tick).collect();
        assert_eq!(ticks, vec![1000, 2000, 2500, 3000]);
        assert_eq!(s, schedule(&scripted, Some(random), 4.0, 0.001));
        for p in [s[0], s[1], s[3]] {
            let PushAmount::Velocity(dv) = p.push.amount else { panic!("random pushes are velocity changes") };
            assert!(dv[0].abs() < 0.5 && dv[1].abs() < 0.5 && dv[2] == 0.0 && dv[0] != dv[1]);
        }
        let other = schedule(&scripted, Some(RandomPushes { seed: 4, ..random }), 4.0, 0.001);
        assert_ne!(s[0], other[0]);
    }
}
