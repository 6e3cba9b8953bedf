//! Fault injection: what a launch file's `[[fault]]` tables ask each service to do wrong, and when.
//!
//! Windows are in simulation time, `from_s <= t < until_s`, so lockstep runs with faults stay
//! deterministic. (`pause` is the launcher's: SIGSTOP/SIGCONT on the wall clock since the stack
//! became ready.) The launcher validates the list and hands it to every service as JSON
//! (`--faults RUN_DIR/faults.json`); each service looks up the faults addressed to it.
//!
//! | kind   | process                     | effect |
//! |--------|-----------------------------|--------|
//! | drop   | physics, estimator, planner, controller | every `every`-th sample it publishes in the window is lost (its sequence number is used, so receivers count a gap) |
//! | delay  | controller                  | each Command in the window is sent `delay_us` late |
//! | freeze | physics                     | Sensors repeat the last reading taken before the window (new sequence numbers and ticks) |
//! | nan    | controller                  | the torque law gets a NaN set-point in the window (the guard must catch it) |
//! | pause  | any                         | SIGSTOP at `from_s`, SIGCONT at `until_s` |

use anyhow::{anyhow, bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    Drop,
    Delay,
    Freeze,
    Nan,
    Pause,
}

impl FaultKind {
    /// The processes a fault of this kind may be addressed to.
    pub fn processes(self) -> &'static [&'static str] {
        match self {
            FaultKind::Drop => &["physics", "estimator", "planner", "controller"],
            FaultKind::Delay | FaultKind::Nan => &["controller"],
            FaultKind::Freeze => &["physics"],
            FaultKind::Pause => &["physics", "estimator", "planner", "controller", "viewer"],
        }
    }
}

/// One `[[fault]]` of a launch file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fault {
    pub kind: FaultKind,
    pub process: String,
    /// Start of the window, s.
    pub from_s: f64,
    /// End of the window (exclusive), s.
    pub until_s: f64,
    /// drop: every n-th sample of the window (1 = all of them).
    #[serde(default = "one")]
    pub every: u64,
    /// delay: how late each Command goes out, µs.
    #[serde(default)]
    pub delay_us: u64,
}

fn one() -> u64 {
    1
}

impl Fault {
    /// Whether simulation time `t` (s) is inside the window.
    pub fn active(&self, t: f64) -> bool {
        t >= self.from_s && t < self.until_s
    }

    /// The problem with this fault, if any, naming the field, value and allowed range.
    pub fn check(&self) -> Result<(), String> {
        if !self.kind.processes().contains(&self.process.as_str()) {
            return Err(format!(
                "field `process`: '{}' cannot take a {:?} fault; allowed: {}",
                self.process,
                self.kind,
                self.kind.processes().join(", ")
            ));
        }
        if !(self.from_s.is_finite() && (0.0..=3600.0).contains(&self.from_s)) {
            return Err(format!("field `from_s`: value {} is outside the allowed range [0, 3600] s", self.from_s));
        }
        if !(self.until_s.is_finite() && self.until_s > self.from_s && self.until_s <= 3600.0) {
            return Err(format!(
                "field `until_s`: value {} must be after from_s ({}) and at most 3600 s",
                self.until_s, self.from_s
            ));
        }
        if !(1..=1_000_000).contains(&self.every) {
            return Err(format!("field `every`: value {} is outside the allowed range 1..=1000000", self.every));
        }
        match self.kind {
            FaultKind::Delay if !(1..=1_000_000).contains(&self.delay_us) => {
                Err(format!("field `delay_us`: value {} is outside the allowed range 1..=1000000 µs", self.delay_us))
            }
            FaultKind::Delay => Ok(()),
            _ if self.delay_us != 0 => {
                Err(format!("field `delay_us`: only a delay fault takes it (this is {:?})", self.kind))
            }
            _ => Ok(()),
        }
    }
}

/// The faults addressed to one service, and how often they acted.
#[derive(Debug, Clone, Default)]
pub struct Faults {
    list: Vec<Fault>,
    /// Samples dropped, delayed, frozen or poisoned so far.
    pub applied: u64,
    /// Samples seen inside a drop window (counts toward `every`).
    in_drop_window: u64,
}

impl Faults {
    /// No faults.
    pub fn none() -> Self {
        Self::default()
    }

    /// The faults for `process` in the JSON file the launcher wrote (none without a file).
    pub fn load(path: Option<&Path>, process: &str) -> Result<Self> {
        let Some(path) = path else { return Ok(Self::none()) };
        let text =
            std::fs::read_to_string(path).with_context(|| format!("cannot read the fault list {}", path.display()))?;
        let list: Vec<Fault> = serde_json::from_str(&text).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        for (i, f) in list.iter().enumerate() {
            f.check().map_err(|e| anyhow!("{}: fault {}: {e}", path.display(), i + 1))?;
        }
        Ok(Faults { list: list.into_iter().filter(|f| f.process == process).collect(), ..Self::default() })
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    fn active(&self, kind: FaultKind, t: f64) -> Option<&Fault> {
        self.list.iter().find(|f| f.kind == kind && f.active(t))
    }

    /// Whether the sample this service is about to publish at time `t` is to be lost.
    pub fn drop_now(&mut self, t: f64) -> bool {
        let Some(every) = self.active(FaultKind::Drop, t).map(|f| f.every) else { return false };
        self.in_drop_window += 1;
        let drop = self.in_drop_window.is_multiple_of(every);
        self.applied += u64::from(drop);
        drop
    }

    /// How late the Command at time `t` goes out.
    pub fn delay_now(&mut self, t: f64) -> Option<std::time::Duration> {
        let us = self.active(FaultKind::Delay, t)?.delay_us;
        self.applied += 1;
        Some(std::time::Duration::from_micros(us))
    }

    /// Whether the sensors are frozen at time `t`.
    pub fn freeze_now(&mut self, t: f64) -> bool {
        let frozen = self.active(FaultKind::Freeze, t).is_some();
        self.applied += u64::from(frozen);
        frozen
    }

    /// Whether the torque law gets a NaN at time `t`.
    pub fn nan_now(&mut self, t: f64) -> bool {
        let nan = self.active(FaultKind::Nan, t).is_some();
        self.applied += u64::from(nan);
        nan
    }
}

/// Check a launch file's faults; the error names the fault (1-based) and the field.
pub fn check_faults(faults: &[Fault]) -> Result<()> {
    for (i, f) in faults.iter().enumerate() {
        if let Err(e) = f.check() {
            bail!("fault {} ({:?} on {}): {e}", i + 1, f.kind, f.process);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fault(kind: FaultKind, process: &str) -> Fault {
        Fault {
            kind,
            process: process.into(),
            from_s: 1.0,
            until_s: 2.0,
            every: 1,
            delay_us: if kind == FaultKind::Delay { 500 } else { 0 },
        }
    }

    #[test]
    fn windows_and_every() {
        let mut f = Faults { list: vec![Fault { every: 3, ..fault(FaultKind::Drop, "physics") }], ..Faults::default() };
        assert!(!f.drop_now(0.999));
        let dropped: Vec<bool> = (0..6).map(|i| f.drop_now(1.0 + i as f64 * 1e-3)).collect();
        assert_eq!(dropped, [false, false, true, false, false, true]);
        assert!(!f.drop_now(2.0), "the window is half-open");
        assert_eq!(f.applied, 2);
        assert!(f.delay_now(1.5).is_none(), "a drop fault is not a delay");
    }

    #[test]
    fn bad_faults_are_named() {
        assert!(fault(FaultKind::Freeze, "physics").check().is_ok());
        let e = fault(FaultKind::Freeze, "planner").check().unwrap_err();
        assert!(e.contains("`process`") && e.contains("planner") && e.contains("physics"), "{e}");
        let e = Fault { until_s: 0.5, ..fault(FaultKind::Nan, "controller") }.check().unwrap_err();
        assert!(e.contains("`until_s`"), "{e}");
        let e = Fault { from_s: f64::NAN, ..fault(FaultKind::Nan, "controller") }.check().unwrap_err();
        assert!(e.contains("`from_s`"), "{e}");
        let e = Fault { delay_us: 0, ..fault(FaultKind::Delay, "controller") }.check().unwrap_err();
        assert!(e.contains("`delay_us`"), "{e}");
        let e = Fault { every: 0, ..fault(FaultKind::Drop, "estimator") }.check().unwrap_err();
        assert!(e.contains("`every`"), "{e}");
        assert!(check_faults(&[fault(FaultKind::Pause, "viewer"), fault(FaultKind::Delay, "physics")])
            .unwrap_err()
            .to_string()
            .starts_with("fault 2 (Delay on physics)"));
    }
}
