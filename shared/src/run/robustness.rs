//! The robustness campaign's plain part (`quadvtc robustness`): the axes of the map, what a
//! magnitude on each does to the run's world, when a run counts as survived, the bisection for
//! the largest survived magnitude, and the campaign's results (merged from shards, compared).
//!
//! No physics here: the launcher runs each trial in the in-process stack and hands back its
//! ground truth ([`TrialOutcome::judge`]). Magnitudes are SI (m/s, deg, m, kg, a share) and made
//! dimensionless for the table: a push as Δv/√(g·h) with h the stance height, a step or rough
//! ground as a share of the gait's step height, a payload as a share of the robot's mass, low
//! friction as the share of the friction taken away, the mass scale less one.

use crate::config::Config;
use crate::world::pushes::{Push, PushAmount, PushFrame};
use crate::world::terrain::{HeightGrid, TerrainShape};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// g, m/s².
const G: f64 = 9.81;

/// One axis of the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    PushLateral,
    PushForward,
    PushBackward,
    SlopeUp,
    SlopeDown,
    StepUp,
    StepDown,
    Rough,
    PayloadCentre,
    PayloadOffset,
    LowFriction,
    /// A 10° slope up (down) with a share of the friction taken away.
    SlipperySlopeUp,
    SlipperySlopeDown,
    MassScale,
}

/// The pushes' phases: this many, evenly over the gait cycle.
pub const PUSH_PHASES: usize = 8;

impl Axis {
    pub const ALL: [Axis; 14] = [
        Axis::PushLateral,
        Axis::PushForward,
        Axis::PushBackward,
        Axis::SlopeUp,
        Axis::SlopeDown,
        Axis::StepUp,
        Axis::StepDown,
        Axis::Rough,
        Axis::PayloadCentre,
        Axis::PayloadOffset,
        Axis::LowFriction,
        Axis::SlipperySlopeUp,
        Axis::SlipperySlopeDown,
        Axis::MassScale,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Axis::PushLateral => "push_lateral",
            Axis::PushForward => "push_forward",
            Axis::PushBackward => "push_backward",
            Axis::SlopeUp => "slope_up",
            Axis::SlopeDown => "slope_down",
            Axis::StepUp => "step_up",
            Axis::StepDown => "step_down",
            Axis::Rough => "rough",
            Axis::PayloadCentre => "payload_centre",
            Axis::PayloadOffset => "payload_offset",
            Axis::LowFriction => "low_friction",
            Axis::SlipperySlopeUp => "slippery_slope_up",
            Axis::SlipperySlopeDown => "slippery_slope_down",
            Axis::MassScale => "mass_scale",
        }
    }

    pub fn parse(text: &str) -> Result<Axis, String> {
        Axis::ALL.into_iter().find(|a| a.name() == text).ok_or_else(|| {
            let names: Vec<&str> = Axis::ALL.iter().map(|a| a.name()).collect();
            format!("unknown axis '{text}'; the axes are {}", names.join(", "))
        })
    }

    pub fn is_push(self) -> bool {
        matches!(self, Axis::PushLateral | Axis::PushForward | Axis::PushBackward)
    }

    /// A walk on a slope, judged also by its attitude against the posture reference.
    pub fn is_slope(self) -> bool {
        matches!(self, Axis::SlopeUp | Axis::SlopeDown | Axis::SlipperySlopeUp | Axis::SlipperySlopeDown)
    }

    /// The SI unit of a magnitude, and of its dimensionless form.
    pub fn units(self) -> (&'static str, &'static str) {
        match self {
            Axis::PushLateral | Axis::PushForward | Axis::PushBackward => ("m/s", "Δv/√(g·h)"),
            Axis::SlopeUp | Axis::SlopeDown => ("deg", "rad"),
            Axis::StepUp | Axis::StepDown => ("mm", "× step height"),
            Axis::Rough => ("mm p2p", "× step height"),
            Axis::PayloadCentre | Axis::PayloadOffset => ("kg", "× robot mass"),
            Axis::LowFriction | Axis::SlipperySlopeUp | Axis::SlipperySlopeDown => ("of μ", "share of μ taken"),
            Axis::MassScale => ("× mass − 1", "× mass − 1"),
        }
    }
}

/// The robot-dependent scales that make magnitudes dimensionless.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Scales {
    /// Stance height h, m.
    pub stance_height_m: f64,
    /// The gait's step height, m.
    pub step_height_m: f64,
    /// The URDF's total mass, kg.
    pub mass_kg: f64,
    /// The front hips' x in the body frame, m (where an off-centre payload sits, halfway).
    pub front_hip_x_m: f64,
    /// The robot's foot-to-foot length, m (the steps' first edge is placed ahead of it).
    pub feet_span_x_m: f64,
}

impl Scales {
    /// The dimensionless form of `si` on `axis`.
    pub fn dimensionless(&self, axis: Axis, si: f64) -> f64 {
        match axis {
            Axis::PushLateral | Axis::PushForward | Axis::PushBackward => si / (G * self.stance_height_m).sqrt(),
            Axis::SlopeUp | Axis::SlopeDown => si.to_radians(),
            Axis::StepUp | Axis::StepDown | Axis::Rough => si * 1e-3 / self.step_height_m,
            Axis::PayloadCentre | Axis::PayloadOffset => si / self.mass_kg,
            Axis::LowFriction | Axis::SlipperySlopeUp | Axis::SlipperySlopeDown | Axis::MassScale => si,
        }
    }

    /// The largest magnitude tried on `axis`, SI.
    pub fn range(&self, axis: Axis) -> f64 {
        match axis {
            Axis::PushLateral | Axis::PushForward | Axis::PushBackward => 1.5 * (G * self.stance_height_m).sqrt(),
            Axis::SlopeUp | Axis::SlopeDown => 30.0,
            Axis::StepUp | Axis::StepDown | Axis::Rough => 5.0 * self.step_height_m * 1e3,
            Axis::PayloadCentre | Axis::PayloadOffset => 2.0 * self.mass_kg,
            Axis::LowFriction | Axis::SlipperySlopeUp | Axis::SlipperySlopeDown => 0.95,
            Axis::MassScale => 2.0,
        }
    }
}

/// The foot placement issue's target on `axis`, dimensionless (`None`: no target). Pushes
/// 0.35·√(g·h); slopes 10°; steps 0.5 step heights; rough ground 0.3 step heights; payloads
/// 30 % of the mass at the centre, 15 % off centre; friction: flat ground at μ 0.25 of the
/// paper's 0.9, and μ 0.35 on a 10° slope up and down.
pub fn target(axis: Axis) -> Option<f64> {
    match axis {
        Axis::PushLateral | Axis::PushForward | Axis::PushBackward => Some(0.35),
        Axis::SlopeUp | Axis::SlopeDown => Some(10f64.to_radians()),
        Axis::StepUp | Axis::StepDown => Some(0.5),
        Axis::Rough => Some(0.3),
        Axis::PayloadCentre => Some(0.30),
        Axis::PayloadOffset => Some(0.15),
        Axis::LowFriction => Some(1.0 - 0.25 / 0.9),
        Axis::SlipperySlopeUp | Axis::SlipperySlopeDown => Some(1.0 - 0.35 / 0.9),
        Axis::MassScale => None,
    }
}

impl Scales {
    /// The SI magnitude of `dimensionless` on `axis` (the inverse of [`Scales::dimensionless`]).
    pub fn si(&self, axis: Axis, dimensionless: f64) -> f64 {
        match axis {
            Axis::PushLateral | Axis::PushForward | Axis::PushBackward => {
                dimensionless * (G * self.stance_height_m).sqrt()
            }
            Axis::SlopeUp | Axis::SlopeDown => dimensionless.to_degrees(),
            Axis::StepUp | Axis::StepDown | Axis::Rough => dimensionless * self.step_height_m * 1e3,
            Axis::PayloadCentre | Axis::PayloadOffset => dimensionless * self.mass_kg,
            Axis::LowFriction | Axis::SlipperySlopeUp | Axis::SlipperySlopeDown | Axis::MassScale => dimensionless,
        }
    }
}

/// The slippery slopes' angle, deg: the slopes' target.
pub const SLIPPERY_SLOPE_DEG: f64 = 10.0;

/// When in a run a push comes: after the start-up stand and two gait periods, at `phase` of
/// `PUSH_PHASES` through the next one, s.
pub fn push_time(config: &Config, phase: usize) -> f64 {
    config.startup + config.gait.period * (2.0 + phase as f64 / PUSH_PHASES as f64)
}

/// `config` with `magnitude` (SI) on `axis` (a push at `phase`), for a run of `duration` s.
pub fn apply(config: &Config, scales: &Scales, axis: Axis, magnitude: f64, phase: usize) -> Config {
    let mut c = config.clone();
    let w = &mut c.world;
    let push = |dv: [f64; 3]| Push {
        at: push_time(config, phase),
        amount: PushAmount::Velocity(dv),
        frame: PushFrame::Heading,
    };
    match axis {
        Axis::PushLateral => w.pushes = vec![push([0.0, magnitude, 0.0])],
        Axis::PushForward => w.pushes = vec![push([magnitude, 0.0, 0.0])],
        Axis::PushBackward => w.pushes = vec![push([-magnitude, 0.0, 0.0])],
        Axis::SlopeUp | Axis::SlopeDown => {
            let sign = if axis == Axis::SlopeUp { 1.0 } else { -1.0 };
            w.terrain.shape = TerrainShape::Slope { angle: sign * magnitude.to_radians(), heading: 0.0 };
        }
        Axis::StepUp | Axis::StepDown => {
            let sign = if axis == Axis::StepUp { 1.0 } else { -1.0 };
            // One curb, its edge a foot radius's worth ahead of the front feet plus a tenth of
            // the span: every foot crosses it within the walk.
            w.terrain.shape = TerrainShape::Steps {
                height: sign * magnitude.max(1e-3) * 1e-3,
                depth: 100.0,
                distance: scales.feet_span_x_m / 2.0 + 0.1 * scales.feet_span_x_m,
                count: 1,
            };
        }
        Axis::Rough => {
            let correlation = (2.0 * config.gait.step_length).max(0.05);
            let reach = 2.0 + config.gait.ideal_speed() * config.duration;
            let cell = (correlation / 8.0).clamp(0.005, 0.02);
            w.terrain.shape = TerrainShape::Grid(HeightGrid::rough(
                [-1.0, reach],
                [-1.0, 1.0],
                cell,
                magnitude * 1e-3,
                correlation,
                1,
            ));
        }
        Axis::PayloadCentre => w.payload.mass = magnitude,
        Axis::PayloadOffset => {
            w.payload.mass = magnitude;
            w.payload.offset = [0.5 * scales.front_hip_x_m, 0.0, 0.0];
        }
        Axis::LowFriction => {
            w.terrain.friction = config.world.terrain.friction * (1.0 - magnitude);
        }
        Axis::SlipperySlopeUp | Axis::SlipperySlopeDown => {
            let sign = if axis == Axis::SlipperySlopeUp { 1.0 } else { -1.0 };
            w.terrain.shape = TerrainShape::Slope { angle: sign * SLIPPERY_SLOPE_DEG.to_radians(), heading: 0.0 };
            w.terrain.friction = config.world.terrain.friction * (1.0 - magnitude);
        }
        Axis::MassScale => c.physics.mass_scale = 1.0 + magnitude,
    }
    c
}

/// What a trial's run showed, computed by the launcher from its ground truth.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrialOutcome {
    /// When it fell (over the terrain), s.
    pub fell_at_s: Option<f64>,
    /// Forward travel over the walk as a share of the gait's ideal.
    pub travel_share: f64,
    /// The latest time roll or pitch was outside the undisturbed band widened by 3°, s.
    pub last_outside_band_s: Option<f64>,
    /// On a slope: the largest |roll| or |pitch| against the posture reference (the terrain's
    /// surface under the body, or level) while walking, deg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub off_reference_max_deg: Option<f64>,
    /// The run could not start or went on (a set-point out of reach, …): why.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refused: Option<String>,
    /// When the engine's world stopped being physical, s (the trial ends there): the
    /// simulator's failure, not the robot's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub diverged_at_s: Option<f64>,
}

/// How a trial counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    Survived,
    Fell,
    /// Roll or pitch not back within 3° of the undisturbed band within 1 s of the push.
    NotRecovered,
    /// On a slope, roll or pitch more than 3° off the posture reference while walking.
    OffReference,
    /// Less than 80 % of the ideal travel.
    ShortTravel,
    Refused,
    /// The physics engine's world stopped being physical before the trial could tell.
    Diverged,
}

/// Roll and pitch back within this of the undisturbed band…, deg
pub const BAND_MARGIN_DEG: f64 = 3.0;
/// …within this long after a push, s.
pub const RECOVERY_S: f64 = 1.0;
/// The least travel, share of the ideal.
pub const MIN_TRAVEL_SHARE: f64 = 0.8;
/// On a slope, the most roll or pitch off the posture reference, deg.
pub const MAX_OFF_REFERENCE_DEG: f64 = 3.0;

impl TrialOutcome {
    /// The verdict, for a push at `push_at` s (if any).
    pub fn judge(&self, push_at: Option<f64>) -> Verdict {
        if self.refused.is_some() {
            return Verdict::Refused;
        }
        if self.diverged_at_s.is_some() {
            return Verdict::Diverged;
        }
        if self.fell_at_s.is_some() {
            return Verdict::Fell;
        }
        if let (Some(at), Some(last)) = (push_at, self.last_outside_band_s) {
            if last > at + RECOVERY_S {
                return Verdict::NotRecovered;
            }
        }
        if self.off_reference_max_deg.is_some_and(|d| d > MAX_OFF_REFERENCE_DEG) {
            return Verdict::OffReference;
        }
        if self.travel_share < MIN_TRAVEL_SHARE {
            return Verdict::ShortTravel;
        }
        Verdict::Survived
    }
}

/// One trial as the campaign keeps it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    pub magnitude: f64,
    pub verdict: Verdict,
    pub outcome: TrialOutcome,
}

/// One bisection's result: axis × controller (× push phase).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bisection {
    pub axis: Axis,
    pub controller: String,
    /// The push's phase (of [`PUSH_PHASES`]); 0 for other axes.
    pub phase: usize,
    /// The largest magnitude survived (SI), and the smallest that was not (`None`: the whole
    /// range survived).
    pub survived: f64,
    pub failed: Option<f64>,
    /// How the smallest failure failed.
    pub failed_by: Option<Verdict>,
    pub trials: Vec<Trial>,
}

/// The bisection's next magnitude to try, or `None` when it is done: the top of the range
/// first, then halving [survived, failed] `steps` times.
pub fn next_magnitude(range: f64, trials: &[Trial], steps: usize) -> Option<f64> {
    let (lo, hi) = bounds(range, trials);
    if trials.is_empty() {
        return Some(range);
    }
    let hi = hi?;
    (trials.len() <= steps).then_some(0.5 * (lo + hi))
}

/// The largest survived and smallest failed magnitude among `trials` (0 survives by default:
/// the undisturbed run is judged on its own).
pub fn bounds(_range: f64, trials: &[Trial]) -> (f64, Option<f64>) {
    let lo = trials.iter().filter(|t| t.verdict == Verdict::Survived).map(|t| t.magnitude).fold(0.0, f64::max);
    let hi = trials
        .iter()
        .filter(|t| t.verdict != Verdict::Survived)
        .map(|t| t.magnitude)
        .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.min(x))));
    (lo, hi)
}

/// A campaign's task: one bisection to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Task {
    pub axis: Axis,
    pub controller: usize,
    pub phase: usize,
}

/// Every task of a campaign over `axes` and `controllers` (indices), in a fixed order, and the
/// share `shard` = (I, N) of them: every N-th from the I-th.
pub fn tasks(axes: &[Axis], controllers: usize, shard: (usize, usize)) -> Vec<Task> {
    let mut all = Vec::new();
    for &axis in axes {
        for controller in 0..controllers {
            for phase in 0..if axis.is_push() { PUSH_PHASES } else { 1 } {
                all.push(Task { axis, controller, phase });
            }
        }
    }
    all.into_iter().enumerate().filter(|(k, _)| k % shard.1 == shard.0).map(|(_, t)| t).collect()
}

/// One controller's undisturbed run: its figures, and its roll and pitch band while walking.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    pub outcome: TrialOutcome,
    pub verdict: Verdict,
    pub roll_band_deg: [f64; 2],
    pub pitch_band_deg: [f64; 2],
}

/// A campaign's results: what it ran on, each controller's baseline, each bisection.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Campaign {
    /// The robot's name and URDF file name, the config's checksum (CRC-32 of its text).
    pub robot: String,
    pub config_crc32: u32,
    pub controllers: Vec<String>,
    pub axes: Vec<Axis>,
    pub steps: usize,
    pub duration_s: f64,
    pub scales: Scales,
    /// The share of the tasks this holds, `[I, N]` (`[0, 1]`: all).
    pub shard: [usize; 2],
    pub baselines: BTreeMap<String, Baseline>,
    pub bisections: Vec<Bisection>,
}

impl Campaign {
    /// The worst phase's bisection of `axis` for `controller`.
    pub fn worst(&self, axis: Axis, controller: &str) -> Option<&Bisection> {
        self.bisections
            .iter()
            .filter(|b| b.axis == axis && b.controller == controller)
            .min_by(|a, b| a.survived.total_cmp(&b.survived).then(a.phase.cmp(&b.phase)))
    }

    /// Join shards of one campaign: the same robot, config, controllers, axes, steps, duration
    /// and baselines, every shard of N once.
    pub fn merge(mut shards: Vec<Campaign>) -> Result<Campaign, String> {
        let Some(first) = shards.first().cloned() else { return Err("no campaign to merge".into()) };
        let n = first.shard[1];
        let mut seen = vec![false; n];
        for s in &shards {
            let same = s.robot == first.robot
                && s.config_crc32 == first.config_crc32
                && s.controllers == first.controllers
                && s.axes == first.axes
                && s.steps == first.steps
                && s.duration_s == first.duration_s
                && s.baselines == first.baselines;
            if !same {
                return Err(format!(
                    "shard {}/{} is not of the same campaign as shard {}/{} (robot, config, controllers, axes, steps, duration or baselines differ)",
                    s.shard[0], s.shard[1], first.shard[0], first.shard[1]
                ));
            }
            if s.shard[1] != n || s.shard[0] >= n || seen[s.shard[0]] {
                return Err(format!("shard {}/{} is repeated or not one of {n}", s.shard[0], s.shard[1]));
            }
            seen[s.shard[0]] = true;
        }
        if let Some(missing) = seen.iter().position(|s| !s) {
            return Err(format!("shard {missing}/{n} is missing"));
        }
        let all: Vec<Bisection> = shards.drain(..).flat_map(|s| s.bisections).collect();
        let mut merged = Campaign { shard: [0, 1], bisections: all, ..first };
        merged.sort();
        Ok(merged)
    }

    /// Sort the bisections in task order (axis, controller, phase).
    pub fn sort(&mut self) {
        let controllers = self.controllers.clone();
        self.bisections.sort_by_key(|b| {
            (b.axis, controllers.iter().position(|c| *c == b.controller).unwrap_or(usize::MAX), b.phase)
        });
    }
}

/// The table, axis × controller: the worst phase's largest survived magnitude, SI and
/// dimensionless, and how and at what (dimensionless) magnitude the first failure above it
/// failed; a `≥` where the whole range held.
pub fn markdown(c: &Campaign) -> String {
    let mut out = format!(
        "# Robustness: {}\n\nLargest magnitude survived (worst of {PUSH_PHASES} gait phases for pushes), {} bisection steps, {} s runs. Survived: no fall, roll and pitch back within {BAND_MARGIN_DEG}° of the undisturbed band within {RECOVERY_S} s of a push, on slopes roll and pitch within {MAX_OFF_REFERENCE_DEG}° of the posture reference, ≥ {:.0} % of the ideal travel.\n\n",
        c.robot, c.steps, c.duration_s, MIN_TRAVEL_SHARE * 100.0
    );
    out.push_str("| controller | undisturbed | travel |\n|---|---|---|\n");
    for (name, b) in &c.baselines {
        out.push_str(&format!("| {name} | {:?} | {:.0} % |\n", b.verdict, b.outcome.travel_share * 100.0));
    }
    out.push_str("\n| # | axis | unit |");
    for name in &c.controllers {
        out.push_str(&format!(" {name} | {name} (dimensionless) | {name} fails by (at) |"));
    }
    out.push_str("\n|---|---|---|");
    for _ in &c.controllers {
        out.push_str("---|---|---|");
    }
    out.push('\n');
    for (k, &axis) in c.axes.iter().enumerate() {
        let (unit, dimensionless) = axis.units();
        out.push_str(&format!("| {k} | {} | {unit} ({dimensionless}) |", axis.name()));
        for name in &c.controllers {
            match c.worst(axis, name) {
                Some(b) => {
                    let ge = if b.failed.is_none() { "≥ " } else { "" };
                    // The failed magnitude beside the survived one: their gap is the map's
                    // resolution on this axis, which two engines' figures are compared within.
                    let by = match (b.failed_by, b.failed) {
                        (Some(v), Some(m)) => format!("{v:?} at {:.3}", c.scales.dimensionless(axis, m)),
                        (Some(v), None) => format!("{v:?}"),
                        (None, _) => "—".to_string(),
                    };
                    out.push_str(&format!(
                        " {ge}{:.3} | {ge}{:.3} | {by} |",
                        b.survived,
                        c.scales.dimensionless(axis, b.survived)
                    ));
                }
                None => out.push_str(" — | — | — |"),
            }
        }
        out.push('\n');
    }
    out
}

/// The same campaign at several sensor seeds (`quadvtc robustness --seeds`): a cell that moves
/// by a bisection step with the noise's draw is on an edge, one that does not is the robot's.
/// Each axis and law: the worst phase's survived magnitude (dimensionless) at each seed, their
/// median and their spread in bisection steps; with two laws, at how many seeds the first
/// survives at least as much as the second. `campaigns[k]` ran at `seeds[k]`; all share the
/// axes, laws, steps and scales of the first.
pub fn seeds_markdown(seeds: &[u64], campaigns: &[Campaign]) -> String {
    let Some(first) = campaigns.first() else { return String::new() };
    let list: Vec<String> = seeds.iter().map(|s| s.to_string()).collect();
    let mut out = format!(
        "# Robustness at {} sensor seeds: {}\n\nEach cell: the worst phase's survived magnitude (dimensionless; ≥: the whole range held) at seeds {}, the median, and the spread (max − min) in bisection steps of the range. Each seed's whole campaign is in seed-S/.\n\n",
        seeds.len(),
        first.robot,
        list.join(", ")
    );
    let pair = (first.controllers.len() == 2).then(|| (&first.controllers[0], &first.controllers[1]));
    out.push_str("| axis | controller | at each seed | median | spread (steps) |");
    if let Some((a, b)) = pair {
        out.push_str(&format!(" {a} ≥ {b} |"));
    }
    out.push_str("\n|---|---|---|---|---|");
    if pair.is_some() {
        out.push_str("---|");
    }
    out.push('\n');
    for &axis in &first.axes {
        let resolution = first.scales.range(axis) / 2f64.powi(first.steps as i32);
        let worst = |c: &Campaign, name: &str| c.worst(axis, name).map(|b| (b.survived, b.failed.is_none()));
        for (k, name) in first.controllers.iter().enumerate() {
            let cells: Vec<(f64, bool)> = campaigns.iter().filter_map(|c| worst(c, name)).collect();
            if cells.len() != campaigns.len() {
                continue;
            }
            let shown: Vec<String> = cells
                .iter()
                .map(|&(v, held)| format!("{}{:.3}", if held { "≥" } else { "" }, first.scales.dimensionless(axis, v)))
                .collect();
            let values: Vec<f64> = cells.iter().map(|c| c.0).collect();
            let median = crate::run::metrics::median(values.clone());
            let (low, high) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
            let spread = (high - low) / resolution;
            out.push_str(&format!(
                "| {} | {name} | {} | {:.3} | {spread:.0} |",
                axis.name(),
                shown.join(", "),
                first.scales.dimensionless(axis, median)
            ));
            if let Some((a, b)) = pair {
                if k == 0 {
                    let ahead = campaigns
                        .iter()
                        .filter(|c| match (worst(c, a), worst(c, b)) {
                            (Some((x, x_held)), Some((y, _))) => x_held || x >= y,
                            _ => false,
                        })
                        .count();
                    out.push_str(&format!(" {ahead} of {} |", campaigns.len()));
                } else {
                    out.push_str(" |");
                }
            }
            out.push('\n');
        }
    }
    out
}

#[cfg(test)]
#[path = "robustness_tests.rs"]
mod tests;
