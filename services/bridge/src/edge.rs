//! Velocity commands from the network, checked before the planner sees them: size, form,
//! finite numbers, within reach of the legs, and at most so many a second per peer. What fails is
//! refused and counted, and never reaches the control path.

use crate::security::CommandLimits;
use quadvtc_shared::control::command::{BodyVelocity, StepLimits};
use quadvtc_shared::data::messages::VelocityCommand;
use std::collections::BTreeMap;

/// Why a command was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Refusal {
    /// More bytes than `commands.max_bytes`.
    Oversized,
    /// Not a VelocityCommand (JSON with its fields).
    Malformed,
    /// A NaN or an infinity.
    NotFinite,
    /// A step more than `commands.max_over_reach` times what the legs reach, or `stand` not 0/1.
    OutOfRange,
    /// Faster than `commands.max_rate_hz` for this peer.
    TooFast,
}

impl Refusal {
    pub fn name(self) -> &'static str {
        match self {
            Refusal::Oversized => "oversized",
            Refusal::Malformed => "malformed",
            Refusal::NotFinite => "not_finite",
            Refusal::OutOfRange => "out_of_range",
            Refusal::TooFast => "too_fast",
        }
    }
}

/// One peer's counts.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PeerCommands {
    pub relayed: u64,
    /// Refused, by reason ([`Refusal::name`]).
    pub refused: BTreeMap<String, u64>,
}

/// A token bucket: `rate` a second, `burst` at once.
#[derive(Debug, Clone, Copy)]
struct Bucket {
    tokens: f64,
    last_s: f64,
}

/// The gate: one per bridge.
#[derive(Debug)]
pub struct CommandGate {
    limits: CommandLimits,
    reach: StepLimits,
    buckets: BTreeMap<String, Bucket>,
    /// Per peer name.
    pub peers: BTreeMap<String, PeerCommands>,
}

/// A command and what to say about a refusal the first time a peer gets it.
pub type Checked = Result<VelocityCommand, (Refusal, String)>;

impl CommandGate {
    pub fn new(limits: CommandLimits, reach: StepLimits) -> Self {
        CommandGate { limits, reach, buckets: BTreeMap::new(), peers: BTreeMap::new() }
    }

    fn burst(&self) -> f64 {
        (self.limits.max_rate_hz / 5.0).max(2.0)
    }

    /// Check `payload` from `peer` at time `now_s` (s, monotonic).
    pub fn check(&mut self, peer: &str, payload: &[u8], now_s: f64) -> Checked {
        let checked = self.judge(peer, payload, now_s);
        let counts = self.peers.entry(peer.to_string()).or_default();
        match &checked {
            Ok(_) => counts.relayed += 1,
            Err((r, _)) => *counts.refused.entry(r.name().to_string()).or_default() += 1,
        }
        checked
    }

    /// Whether this is the first refusal of its kind for `peer` (to log it once).
    pub fn first_of_its_kind(&self, peer: &str, refusal: Refusal) -> bool {
        self.peers.get(peer).and_then(|p| p.refused.get(refusal.name())) == Some(&1)
    }

    pub fn refused_total(&self) -> u64 {
        self.peers.values().flat_map(|p| p.refused.values()).sum()
    }

    pub fn relayed_total(&self) -> u64 {
        self.peers.values().map(|p| p.relayed).sum()
    }

    fn judge(&mut self, peer: &str, payload: &[u8], now_s: f64) -> Checked {
        // The rate first: a flood costs a counter, not a parse.
        let (burst, rate) = (self.burst(), self.limits.max_rate_hz);
        let bucket = self.buckets.entry(peer.to_string()).or_insert(Bucket { tokens: burst, last_s: now_s });
        bucket.tokens = (bucket.tokens + (now_s - bucket.last_s).max(0.0) * rate).min(burst);
        bucket.last_s = now_s;
        if bucket.tokens < 1.0 {
            return Err((Refusal::TooFast, format!("more than {rate} commands a second")));
        }
        bucket.tokens -= 1.0;
        if payload.len() > self.limits.max_bytes {
            return Err((
                Refusal::Oversized,
                format!("{} bytes, more than commands.max_bytes = {}", payload.len(), self.limits.max_bytes),
            ));
        }
        let command: VelocityCommand = crate::decode(payload).map_err(|e| (Refusal::Malformed, e.to_string()))?;
        let (vx, vy, yaw_rate) = (command.vx, command.vy, command.yaw_rate);
        if ![vx, vy, yaw_rate].iter().all(|v| v.is_finite()) {
            return Err((Refusal::NotFinite, format!("vx {vx}, vy {vy}, yaw_rate {yaw_rate}: not finite")));
        }
        if command.stand > 1 {
            return Err((Refusal::OutOfRange, format!("stand = {}: want 0 or 1", command.stand)));
        }
        let v = BodyVelocity { vx, vy, yaw_rate };
        let over = self.reach.over_reach(&v);
        if command.stand == 0 && over > self.limits.max_over_reach {
            return Err((Refusal::OutOfRange, format!("vx {vx} m/s, vy {vy} m/s, yaw_rate {yaw_rate} rad/s asks for steps {over:.1} times what the legs reach (commands.max_over_reach = {})", self.limits.max_over_reach)));
        }
        Ok(command)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector2;

    fn gate() -> CommandGate {
        let feet = [Vector2::new(0.2, 0.1), Vector2::new(0.2, -0.1), Vector2::new(-0.2, 0.1), Vector2::new(-0.2, -0.1)];
        // Steps up to 45 mm; the gait's own 30-mm step is 0.06 m/s.
        let reach = StepLimits { max_step: 0.045, step_length: 0.03, nominal_speed: 0.06, stance_time: 0.5, feet };
        CommandGate::new(CommandLimits { max_rate_hz: 50.0, max_bytes: 256, max_over_reach: 2.0 }, reach)
    }

    fn command(vx: f64, yaw_rate: f64, stand: u8) -> Vec<u8> {
        let c = VelocityCommand { vx, yaw_rate, stand, ..VelocityCommand::default() };
        serde_json::to_vec(&c).unwrap()
    }

    #[test]
    fn a_good_command_passes_and_each_bad_one_is_refused_for_its_own_reason() {
        let mut g = gate();
        let mut t = 0.0;
        let mut at = |g: &mut CommandGate, payload: &[u8]| {
            t += 0.1;
            g.check("laptop", payload, t).map_err(|(r, _)| r)
        };
        assert_eq!(at(&mut g, &command(0.05, 0.1, 0)).unwrap().vx, 0.05);
        // 0.09 m/s needs a 45-mm step: within reach; 0.18 m/s twice it: the planner clamps; 0.19 is refused.
        assert!(at(&mut g, &command(0.18, 0.0, 0)).is_ok());
        assert_eq!(at(&mut g, &command(0.19, 0.0, 0)), Err(Refusal::OutOfRange));
        assert!(at(&mut g, &command(5.0, 0.0, 1)).is_ok(), "a stand ignores the velocities");
        assert_eq!(at(&mut g, &command(0.0, 0.0, 2)), Err(Refusal::OutOfRange));
        // serde_json writes NaN as null: a NaN is sent as text by a client in another language.
        assert_eq!(at(&mut g, br#"{"header":{"seq":0,"tick":0,"sim_time":0.0,"send_time_ns":0},"vx":NaN,"vy":0,"yaw_rate":0,"stand":0}"#), Err(Refusal::Malformed));
        assert_eq!(at(&mut g, br#"{"header":{"seq":0,"tick":0,"sim_time":0.0,"send_time_ns":0},"vx":1e999,"vy":0,"yaw_rate":0,"stand":0}"#), Err(Refusal::Malformed));
        assert_eq!(at(&mut g, &command(f64::NAN, 0.0, 0)), Err(Refusal::Malformed), "null is not a number");
        assert_eq!(at(&mut g, &[b' '; 300]), Err(Refusal::Oversized));
        assert_eq!(at(&mut g, b"{\"vx\": 1}"), Err(Refusal::Malformed));
        let p = &g.peers["laptop"];
        assert_eq!(p.relayed, 3);
        assert_eq!(p.refused["out_of_range"], 2);
        assert_eq!(p.refused["malformed"], 4);
        assert_eq!(g.refused_total(), 7);
        assert!(
            !g.first_of_its_kind("laptop", Refusal::Malformed) && g.first_of_its_kind("laptop", Refusal::Oversized)
        );
    }

    #[test]
    fn numbers_too_big_for_the_step_arithmetic_are_refused() {
        // 1e308 parses, and its steps overflow to infinity: refused, not clamped.
        let mut g = gate();
        assert_eq!(g.check("x", &command(1e308, 1e308, 0), 0.0).map_err(|(r, _)| r), Err(Refusal::OutOfRange));
    }

    #[test]
    fn a_flood_is_held_to_the_rate_per_peer_and_another_peer_is_not_held_by_it() {
        let mut g = gate();
        let ok = command(0.05, 0.0, 0);
        // 1000 commands over 2 s (500 Hz) from one peer against 50 Hz: 100 pass plus the burst of 10.
        let passed = (0..1000).filter(|i| g.check("flood", &ok, *i as f64 * 0.002).is_ok()).count();
        assert!((108..=112).contains(&passed), "{passed}");
        assert_eq!(g.peers["flood"].refused["too_fast"], 1000 - passed as u64);
        assert!(g.check("calm", &ok, 2.0).is_ok());
    }
}
