//! `quadvtc robustness --targets`: each axis once at its target magnitude, pass or fail (the
//! campaign's map is `super::robustness`).

use super::robustness::{Axis, Baseline, Scales, TrialOutcome, Verdict};
use serde::{Deserialize, Serialize};

/// One run at an axis's target magnitude (`quadvtc robustness --targets`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetTrial {
    pub axis: Axis,
    pub controller: String,
    /// The push's phase (0 for the other axes).
    pub phase: usize,
    /// The target, SI and dimensionless.
    pub magnitude: f64,
    pub dimensionless: f64,
    pub verdict: Verdict,
    pub outcome: TrialOutcome,
}

/// `quadvtc robustness --targets`: each axis once at its target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetRun {
    pub robot: String,
    pub config_crc32: u32,
    pub scales: Scales,
    pub baselines: std::collections::BTreeMap<String, Baseline>,
    pub trials: Vec<TargetTrial>,
}

impl TargetRun {
    /// The table: one row per axis, one verdict per law.
    pub fn markdown(&self) -> String {
        let mut laws: Vec<&str> = self.trials.iter().map(|t| t.controller.as_str()).collect();
        laws.dedup();
        let mut out = format!(
            "# Targets: {}

| axis | target | unit |",
            self.robot
        );
        for law in &laws {
            out += &format!(" {law} |");
        }
        out += &format!(
            "
|---|---|---|{}
",
            "---|".repeat(laws.len())
        );
        for axis in Axis::ALL {
            let row: Vec<&TargetTrial> = self.trials.iter().filter(|t| t.axis == axis).collect();
            let Some(first) = row.first() else { continue };
            out += &format!(
                "| {} | {:.3} ({:.3}) | {} ({}) |",
                axis.name(),
                first.magnitude,
                first.dimensionless,
                axis.units().0,
                axis.units().1
            );
            for law in &laws {
                out += &format!(" {} |", verdicts(row.iter().copied().filter(|t| t.controller == *law)));
            }
            out += "
";
        }
        out
    }
}

/// One law's verdict on one axis: "Survived" (with the count of phases when there were several),
/// or each phase that did not, with why.
fn verdicts<'a>(trials: impl Iterator<Item = &'a TargetTrial>) -> String {
    let trials: Vec<&TargetTrial> = trials.collect();
    let failed: Vec<String> = trials
        .iter()
        .filter(|t| t.verdict != Verdict::Survived)
        .map(|t| {
            if trials.len() > 1 {
                format!("{:?} at phase {}", t.verdict, t.phase)
            } else {
                format!("{:?}", t.verdict)
            }
        })
        .collect();
    match (trials.len(), failed.is_empty()) {
        (0, _) => "—".into(),
        (1, true) => "Survived".into(),
        (n, true) => format!("Survived ({n} phases)"),
        _ => failed.join(", "),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::robustness::PUSH_PHASES;

    #[test]
    fn the_targets_table_names_each_phase_that_failed() {
        let at = |axis, controller: &str, phase, verdict| TargetTrial {
            axis,
            controller: controller.into(),
            phase,
            magnitude: 0.5,
            dimensionless: 0.35,
            verdict,
            outcome: TrialOutcome::default(),
        };
        let mut trials: Vec<TargetTrial> =
            (0..PUSH_PHASES).map(|p| at(Axis::PushLateral, "vtc", p, Verdict::Survived)).collect();
        trials[4].verdict = Verdict::Fell;
        trials[6].verdict = Verdict::NotRecovered;
        trials.extend((0..PUSH_PHASES).map(|p| at(Axis::PushForward, "vtc", p, Verdict::Survived)));
        trials.push(at(Axis::SlopeUp, "vtc", 0, Verdict::ShortTravel));
        let run = TargetRun {
            robot: "r".into(),
            config_crc32: 0,
            scales: Scales {
                stance_height_m: 0.2,
                step_height_m: 0.02,
                mass_kg: 2.0,
                front_hip_x_m: 0.1,
                feet_span_x_m: 0.2,
            },
            baselines: Default::default(),
            trials,
        };
        let table = run.markdown();
        let row = |axis: &str| table.lines().find(|l| l.starts_with(&format!("| {axis} |"))).unwrap_or("").to_string();
        assert!(row("push_lateral").ends_with(" Fell at phase 4, NotRecovered at phase 6 |"), "{table}");
        assert!(row("push_forward").ends_with(" Survived (8 phases) |"), "{table}");
        assert!(row("slope_up").ends_with(" ShortTravel |"), "{table}");
    }
}
