//! `quadvtc tune`'s plain part: the settings it searches, how a trot is scored against the bounds
//! of docs/robots.md, and the search. Running a candidate is the caller's (the launcher runs the
//! in-process stack), so the search is tested here without a simulator.
//!
//! A candidate is ranked first by whether its flat trot meets every bound, then by how many of
//! the robustness targets it meets (docs/robustness.md; each axis once at its target, as
//! `quadvtc robustness --targets` runs it), then by its margin on the bounds.
//!
//! The search is coordinate-wise: from the derivation's own rules, each setting in turn tries
//! its other values with the rest held, and keeps one only if it widens the margin. A pass
//! visits every setting once. The order, the values and the tie rule (keep what is held unless
//! strictly better) are fixed, so the result depends only on the scores: the same twice, and
//! with any number of threads.

use super::robustness::{Axis, Verdict};
use super::rules::Rules;
use serde::Serialize;

/// The bounds of docs/robots.md ("What the table says"), each robot at its derived gait.
pub const MIN_TRAVEL_SHARE: f64 = 0.8;
pub const MAX_PITCH_DEG: f64 = 3.0;
pub const MAX_ROLL_DEG: f64 = 2.0;
pub const MIN_SWING_LIFT_SHARE: f64 = 0.5;
pub const MAX_ESTIMATOR_RMSE_DEG: f64 = 0.5;

/// One robot-dependent setting of the derivation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Setting {
    StanceTime,
    StepHeight,
    StanceHeight,
    Stiffness,
    Damping,
    StanceLoad,
}

impl Setting {
    /// In the order the search visits them: the gait's timing and shape first, the joint law
    /// after.
    pub const ALL: [Setting; 6] = [
        Setting::StanceTime,
        Setting::StepHeight,
        Setting::StanceHeight,
        Setting::Stiffness,
        Setting::Damping,
        Setting::StanceLoad,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Setting::StanceTime => "stance time / √(h/g)",
            Setting::StepHeight => "step height / h",
            Setting::StanceHeight => "h / leg",
            Setting::Stiffness => "kp factor",
            Setting::Damping => "kd factor",
            Setting::StanceLoad => "stance load",
        }
    }

    /// The values tried, the derivation's own among them.
    pub fn values(self) -> Vec<f64> {
        match self {
            Setting::StanceTime => vec![1.0, 1.1, 1.2, 1.3],
            Setting::StepHeight => vec![0.09, 0.12, 0.15],
            // A lower or a higher stance than the paper's pose (cos 30°).
            Setting::StanceHeight => [35f64, 30.0, 25.0].map(|a| a.to_radians().cos()).to_vec(),
            Setting::Stiffness => vec![0.5, 1.0, 2.0],
            Setting::Damping => vec![0.5, 1.0, 1.5],
            Setting::StanceLoad => vec![0.5, 0.75, 1.0],
        }
    }

    pub fn get(self, r: &Rules) -> f64 {
        match self {
            Setting::StanceTime => r.stance_per_pendulum_time,
            Setting::StepHeight => r.step_height_per_stance_height,
            Setting::StanceHeight => r.stance_height_per_leg,
            Setting::Stiffness => r.stiffness_factor,
            Setting::Damping => r.damping_factor,
            Setting::StanceLoad => r.stance_load,
        }
    }

    pub fn with(self, r: &Rules, value: f64) -> Rules {
        let mut r = *r;
        match self {
            Setting::StanceTime => r.stance_per_pendulum_time = value,
            Setting::StepHeight => r.step_height_per_stance_height = value,
            Setting::StanceHeight => r.stance_height_per_leg = value,
            Setting::Stiffness => r.stiffness_factor = value,
            Setting::Damping => r.damping_factor = value,
            Setting::StanceLoad => r.stance_load = value,
        }
        r
    }
}

/// What one candidate's trot gave (VTC, flat ground).
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct Figures {
    /// Why it did not run (its gait does not fit the joint limits, a bad config), if so.
    pub refused: Option<String>,
    pub fell: bool,
    pub diverged: bool,
    pub travel_share: f64,
    pub pitch_max_abs_deg: f64,
    pub roll_max_abs_deg: f64,
    pub estimator_rmse_deg: f64,
    /// The smallest swing lift over every leg's swings, as a share of the step height.
    pub min_swing_lift_share: f64,
    /// The share of joint-steps at the effort limit, by role (side swing, hip, knee): shown, not
    /// scored.
    pub saturation_share: [f64; 3],
    /// Each robustness axis run at its target, and its verdict (empty: none were run).
    pub targets: Vec<TargetVerdict>,
}

/// One robustness axis at its target.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TargetVerdict {
    pub axis: Axis,
    pub verdict: Verdict,
}

/// How candidates rank, field by field: `within_bounds` (the margin, but every candidate inside
/// all the bounds has 0), then the robustness targets met, then the margin, then the mean of the
/// five bounds' margins (every travel past the ideal has the same margin).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Score {
    pub within_bounds: f64,
    pub targets_met: usize,
    pub margin: f64,
    pub mean: f64,
}

impl Score {
    /// Whether `self` ranks strictly above `other`.
    pub fn better_than(&self, other: &Score) -> bool {
        let key = |s: &Score| (s.within_bounds, s.targets_met as f64, s.margin, s.mean);
        let (a, b) = (key(self), key(other));
        a.partial_cmp(&b) == Some(std::cmp::Ordering::Greater)
    }
}

impl Figures {
    /// Each bound's margin as a share of the bound (0 at the bound, > 0 inside), with its name.
    /// Travel past the ideal is no margin: it is the stance feet skidding (docs/robots.md).
    fn margins(&self) -> [(f64, &'static str); 5] {
        [
            // Not `min`, which would take a NaN for 1.
            (if self.travel_share > 1.0 { 1.0 } else { self.travel_share } / MIN_TRAVEL_SHARE - 1.0, "travel"),
            (1.0 - self.pitch_max_abs_deg / MAX_PITCH_DEG, "pitch"),
            (1.0 - self.roll_max_abs_deg / MAX_ROLL_DEG, "roll"),
            (self.min_swing_lift_share / MIN_SWING_LIFT_SHARE - 1.0, "swing lift"),
            (1.0 - self.estimator_rmse_deg / MAX_ESTIMATOR_RMSE_DEG, "estimator"),
        ]
        .map(|(m, n)| (if m.is_nan() { -1.0 } else { m }, n)) // a NaN figure is no margin at all
    }

    /// The margin: the worst bound's, and its name. A refused run scores −2, a fall or a
    /// divergence −1.
    pub fn margin(&self) -> (f64, &'static str) {
        if self.refused.is_some() {
            return (-2.0, "refused");
        }
        if self.diverged {
            return (-1.0, "diverged");
        }
        if self.fell {
            return (-1.0, "fell");
        }
        self.margins().into_iter().fold((f64::INFINITY, ""), |worst, m| if m.0 < worst.0 { m } else { worst })
    }

    /// The robustness targets met.
    pub fn targets_met(&self) -> usize {
        self.targets.iter().filter(|t| t.verdict == Verdict::Survived).count()
    }

    /// What ranks candidates ([`Score`]).
    pub fn score(&self) -> Score {
        let (margin, _) = self.margin();
        let mean = if margin > -1.0 { self.margins().iter().map(|m| m.0).sum::<f64>() / 5.0 } else { margin };
        Score { within_bounds: margin.min(0.0), targets_met: self.targets_met(), margin, mean }
    }

    /// The worst of each figure over several runs of one candidate (sensor seeds): a candidate
    /// is as good as its worst run. The targets are the first run's.
    pub fn worst_of(runs: &[Figures]) -> Figures {
        let Some(first) = runs.first() else { return Figures::default() };
        let mut w = first.clone();
        for f in &runs[1..] {
            if w.refused.is_none() {
                w.refused.clone_from(&f.refused);
            }
            w.fell |= f.fell;
            w.diverged |= f.diverged;
            // Written so that a NaN wins: it is no margin.
            let (lo, hi) = (
                |a: f64, b: f64| if b < a || b.is_nan() { b } else { a },
                |a: f64, b: f64| if b > a || b.is_nan() { b } else { a },
            );
            w.travel_share = lo(w.travel_share, f.travel_share);
            w.pitch_max_abs_deg = hi(w.pitch_max_abs_deg, f.pitch_max_abs_deg);
            w.roll_max_abs_deg = hi(w.roll_max_abs_deg, f.roll_max_abs_deg);
            w.estimator_rmse_deg = hi(w.estimator_rmse_deg, f.estimator_rmse_deg);
            w.min_swing_lift_share = lo(w.min_swing_lift_share, f.min_swing_lift_share);
            for (a, b) in w.saturation_share.iter_mut().zip(f.saturation_share) {
                *a = hi(*a, b);
            }
        }
        w
    }
}

/// One candidate tried.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tried {
    pub pass: usize,
    /// The setting this candidate changed (none: the start).
    pub changed: Option<Setting>,
    pub rules: Rules,
    pub figures: Figures,
    pub margin: f64,
    /// The mean of the five bounds' margins (ranks equal margins).
    pub mean_margin: f64,
    pub worst_bound: &'static str,
    pub targets_met: usize,
}

/// The search's result: every candidate in the order tried, and the best.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Search {
    pub tried: Vec<Tried>,
    pub best: Rules,
    pub best_margin: f64,
    pub start_margin: f64,
    pub best_targets_met: usize,
    pub start_targets_met: usize,
    /// The robustness targets each candidate ran.
    pub targets_run: usize,
}

/// How many candidates a search of `passes` passes runs at most.
pub fn candidates(passes: usize) -> usize {
    1 + passes * Setting::ALL.iter().map(|s| s.values().len() - 1).sum::<usize>()
}

/// Coordinate search from `start` over `passes` passes. `evaluate` runs a batch of candidates
/// (in parallel, if it likes) and returns their figures in the same order.
pub fn search(start: Rules, passes: usize, mut evaluate: impl FnMut(&[Rules]) -> Vec<Figures>) -> Search {
    let mut tried = Vec::new();
    let mut record = |pass, changed, rules: Rules, figures: Figures| {
        let (margin, worst_bound) = figures.margin();
        let score = figures.score();
        let targets_met = score.targets_met;
        tried.push(Tried { pass, changed, rules, figures, margin, mean_margin: score.mean, worst_bound, targets_met });
        score
    };
    let first = evaluate(&[start]).into_iter().next().unwrap_or_default();
    let start_score = record(0, None, start, first);
    let (mut best, mut best_score) = (start, start_score);
    for pass in 1..=passes {
        let before = best;
        for setting in Setting::ALL {
            let held = setting.get(&best);
            let batch: Vec<Rules> =
                setting.values().iter().filter(|&&v| v != held).map(|&v| setting.with(&best, v)).collect();
            let figures = evaluate(&batch);
            let mut winner: Option<(Rules, Score)> = None;
            for (rules, f) in batch.into_iter().zip(figures) {
                let score = record(pass, Some(setting), rules, f);
                if score.better_than(&winner.map_or(best_score, |w| w.1)) {
                    winner = Some((rules, score));
                }
            }
            if let Some((rules, score)) = winner {
                (best, best_score) = (rules, score);
            }
        }
        if best == before {
            break;
        }
    }
    let targets_run = tried.iter().map(|t| t.figures.targets.len()).max().unwrap_or(0);
    Search {
        tried,
        best,
        best_margin: best_score.margin,
        start_margin: start_score.margin,
        best_targets_met: best_score.targets_met,
        start_targets_met: start_score.targets_met,
        targets_run,
    }
}

/// The table of what was tried, best last among equals, as markdown.
pub fn markdown(s: &Search) -> String {
    let mut out = String::from("| pass | changed | ");
    out += &Setting::ALL.map(|x| x.name()).join(" | ");
    out += " | travel | pitch max | roll max | min lift | est. RMS | at effort (hip, knee) | margin | mean | worst | targets met | targets missed |\n|---|---|";
    out += &"---|".repeat(Setting::ALL.len() + 11);
    out += "\n";
    for t in &s.tried {
        let values = Setting::ALL.map(|x| format!("{:.3}", x.get(&t.rules)));
        let f = &t.figures;
        out += &format!(
            "| {} | {} | {} | {:.0} % | {:.2}° | {:.2}° | {:.2} | {:.2}° | {:.0} %, {:.0} % | {:+.3} | {:+.3} | {} | {} | {} |\n",
            t.pass,
            t.changed.map_or("(start)", Setting::name),
            values.join(" | "),
            f.travel_share * 100.0,
            f.pitch_max_abs_deg,
            f.roll_max_abs_deg,
            f.min_swing_lift_share,
            f.estimator_rmse_deg,
            f.saturation_share[1] * 100.0,
            f.saturation_share[2] * 100.0,
            t.margin,
            t.mean_margin,
            t.worst_bound,
            if s.targets_run == 0 { "–".to_string() } else { format!("{}/{}", t.targets_met, f.targets.len()) },
            missed(f)
        );
    }
    out
}

/// The axes a candidate missed, by name ("–" if none).
fn missed(f: &Figures) -> String {
    let names: Vec<&str> = f.targets.iter().filter(|t| t.verdict != Verdict::Survived).map(|t| t.axis.name()).collect();
    if names.is_empty() {
        "–".into()
    } else {
        names.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn walking(travel: f64) -> Figures {
        Figures {
            travel_share: travel,
            pitch_max_abs_deg: 1.0,
            roll_max_abs_deg: 0.5,
            estimator_rmse_deg: 0.1,
            min_swing_lift_share: 0.9,
            ..Figures::default()
        }
    }

    #[test]
    fn the_margin_is_the_worst_bound_s_share() {
        let f = Figures { pitch_max_abs_deg: 2.7, ..walking(1.0) };
        assert_eq!(f.margin(), (1.0 - 2.7 / 3.0, "pitch"));
        assert_eq!(walking(0.6).margin(), (0.6 / 0.8 - 1.0, "travel"));
        // Skidding past the ideal is no better than the ideal: the mean decides between them.
        let (fast, exact) = (Figures { pitch_max_abs_deg: 2.0, ..walking(1.2) }, walking(1.0));
        assert_eq!(fast.margin(), (0.25, "travel"));
        assert!(exact.score().better_than(&fast.score()) && !fast.score().better_than(&exact.score()));
        assert_eq!(Figures { fell: true, ..f.clone() }.margin(), (-1.0, "fell"));
        assert_eq!(Figures { refused: Some("no".into()), ..f.clone() }.margin(), (-2.0, "refused"));
        assert_eq!(Figures { travel_share: f64::NAN, ..f }.margin().0, -1.0);
    }

    /// A made-up landscape whose best is known: travel peaks at stance time 1.1 and kp factor
    /// 2; nothing else matters, so every other setting keeps the derivation's value.
    fn landscape(r: &Rules) -> Figures {
        let travel = 0.98 - (r.stance_per_pendulum_time - 1.1).abs() - 0.2 * (r.stiffness_factor - 2.0).abs();
        Figures {
            pitch_max_abs_deg: 0.0,
            roll_max_abs_deg: 0.0,
            estimator_rmse_deg: 0.0,
            min_swing_lift_share: 2.0,
            ..walking(travel)
        }
    }

    #[test]
    fn the_search_finds_the_best_and_keeps_what_does_not_matter() {
        let mut batches = Vec::new();
        let s = search(Rules::default(), 3, |batch| {
            batches.push(batch.len());
            batch.iter().map(landscape).collect()
        });
        let expected = Rules { stance_per_pendulum_time: 1.1, stiffness_factor: 2.0, ..Rules::default() };
        assert_eq!(s.best, expected);
        assert!((s.best_margin - (0.98 / 0.8 - 1.0)).abs() < 1e-12, "{}", s.best_margin);
        assert!(s.best_margin > s.start_margin);
        // Pass 2 changes nothing, so there is no pass 3.
        assert_eq!(s.tried.last().unwrap().pass, 2);
        assert_eq!(s.tried.len(), candidates(2));
        assert_eq!(batches[0], 1);
    }

    fn with_targets(f: Figures, met: usize) -> Figures {
        let targets = Axis::ALL[..4]
            .iter()
            .enumerate()
            .map(|(k, &axis)| TargetVerdict { axis, verdict: if k < met { Verdict::Survived } else { Verdict::Fell } })
            .collect();
        Figures { targets, ..f }
    }

    #[test]
    fn inside_the_bounds_the_targets_met_rank_before_the_margin() {
        let wide = with_targets(walking(1.0), 1);
        let (narrow, outside) =
            (Figures { pitch_max_abs_deg: 2.9, ..with_targets(walking(1.0), 3) }, with_targets(walking(0.7), 4));
        assert!(narrow.margin().0 < wide.margin().0 && narrow.margin().0 > 0.0);
        assert!(narrow.score().better_than(&wide.score()), "more targets met, inside the bounds");
        assert!(wide.score().better_than(&outside.score()), "outside a bound loses, whatever it meets");
        // Outside the bounds, the nearer wins.
        let (near, far) = (with_targets(walking(0.75), 0), with_targets(walking(0.6), 4));
        assert!(near.score().better_than(&far.score()));
        assert_eq!(missed(&narrow), "slope_up");
        assert_eq!(narrow.targets_met(), 3);
    }

    #[test]
    fn a_candidate_is_its_worst_seed() {
        let a = Figures { pitch_max_abs_deg: 2.0, saturation_share: [0.0, 0.1, 0.3], ..with_targets(walking(1.1), 2) };
        let b = Figures { travel_share: 0.9, roll_max_abs_deg: 1.5, saturation_share: [0.0, 0.2, 0.1], ..walking(1.0) };
        let w = Figures::worst_of(&[a.clone(), b]);
        assert_eq!((w.travel_share, w.pitch_max_abs_deg, w.roll_max_abs_deg), (0.9, 2.0, 1.5));
        assert_eq!(w.saturation_share, [0.0, 0.2, 0.3]);
        assert_eq!(w.targets, a.targets, "the targets are the first run's");
        let nan = Figures { travel_share: f64::NAN, ..walking(1.0) };
        assert_eq!(Figures::worst_of(&[a, nan]).margin().0, -1.0);
        assert_eq!(Figures::worst_of(&[walking(1.0), Figures { fell: true, ..walking(1.0) }]).margin(), (-1.0, "fell"));
    }

    #[test]
    fn a_tie_keeps_what_is_held() {
        let s = search(Rules::default(), 1, |batch| batch.iter().map(|_| walking(1.0)).collect());
        assert_eq!(s.best, Rules::default());
        assert_eq!(markdown(&s).lines().count(), 2 + candidates(1));
    }
}
