//! Live parameters: the config values a running stack lets you change, who owns each, and the
//! change itself, checked by the config file's own rules.
//!
//! Keys and values are the config file's (`control.posture.kp`, `gait.step_length_mm`, in its
//! units: mm, degrees). A change edits the run's config text at the key and checks the whole text
//! again with [`Config::parse`]: a bad key or value is refused with the file's own message (the
//! key, the value, the allowed range), and nothing changes. A node takes a change at a tick
//! boundary — before the next tick it answers — and reports it with that tick ([`ParamChange`]),
//! which is what `params.log` holds and what a replay applies again at the same tick.

use crate::config::{Config, ConfigError};
use std::fmt;
use toml_edit::{DocumentMut, Item, Value};

/// The node that applies a key.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Owner {
    Estimator,
    Planner,
    Controller,
}

impl Owner {
    pub const ALL: [Owner; 3] = [Owner::Estimator, Owner::Planner, Owner::Controller];

    pub fn name(self) -> &'static str {
        match self {
            Owner::Estimator => "estimator",
            Owner::Planner => "planner",
            Owner::Controller => "controller",
        }
    }
}

impl fmt::Display for Owner {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The keys that can change while the stack runs, each with its owner.
pub const LIVE_KEYS: [(&str, Owner); 16] = [
    ("control.posture.kp", Owner::Planner),
    ("control.posture.ki", Owner::Planner),
    ("control.posture.max_correction_deg", Owner::Planner),
    ("gait.step_length_mm", Owner::Planner),
    ("gait.step_height_mm", Owner::Planner),
    ("control.vtc.kp", Owner::Controller),
    ("control.vtc.kd", Owner::Controller),
    ("control.olc.kp", Owner::Controller),
    ("control.olc.kd", Owner::Controller),
    ("estimator.kp", Owner::Estimator),
    ("estimator.ki", Owner::Estimator),
    ("estimator.accel_time_constant_s", Owner::Estimator),
    ("estimator.accel_gate_mps2", Owner::Estimator),
    ("estimator.velocity_time_constant_s", Owner::Estimator),
    ("estimator.recovery_kp", Owner::Estimator),
    ("estimator.recovery_time_s", Owner::Estimator),
];

/// Where a change came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ChangeSource {
    /// `quadvtc param set` (the request-response service).
    Live,
    /// A launch file's `[[param]]`.
    Script,
}

/// A change a node applied: a line of `params.log` (JSON).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ParamChange {
    /// The first tick answered with the new value, and its simulation time, s.
    pub tick: u64,
    pub time_s: f64,
    #[serde(rename = "node")]
    pub owner: Owner,
    pub key: String,
    /// The values as the config file writes them (TOML).
    pub old: String,
    pub new: String,
    pub source: ChangeSource,
}

/// A change refused; nothing changed.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamError {
    /// Not a key of the config file.
    UnknownKey { key: String },
    /// A key of the config file that is read at start-up only.
    NotLive { key: String },
    /// Another node's key.
    NotMine { key: String, owner: Owner, asked: Owner },
    /// Not a TOML value, or not the kind the key holds.
    BadValue { key: String, value: String, problem: String },
    /// The config file's rules refuse it (the range).
    Refused { key: String, value: String, error: ConfigError },
}

fn live_keys() -> String {
    LIVE_KEYS.iter().map(|(k, _)| *k).collect::<Vec<_>>().join(", ")
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamError::UnknownKey { key } => {
                write!(f, "{key}: no such key (the keys that change live: {})", live_keys())
            }
            ParamError::NotLive { key } => write!(
                f,
                "{key}: read at start-up only, it cannot change while the stack runs (the keys that can: {})",
                live_keys()
            ),
            ParamError::NotMine { key, owner, asked } => write!(f, "{key} belongs to the {owner}, not the {asked}"),
            ParamError::BadValue { key, value, problem } => write!(f, "{key} = {value}: {problem}; nothing changed"),
            ParamError::Refused { key, value, error } => {
                write!(f, "{key} = {value}: {}; nothing changed", error.problem)
            }
        }
    }
}

impl std::error::Error for ParamError {}

/// The owner of a live key.
pub fn owner_of(key: &str) -> Result<Owner, ParamError> {
    if let Some((_, owner)) = LIVE_KEYS.iter().find(|(k, _)| *k == key) {
        return Ok(*owner);
    }
    // A key of the file that is not live, or none at all.
    let shipped: DocumentMut = include_str!("../../../assets/quadvtc.toml").parse().expect("the shipped config parses");
    if item_at(&shipped, key).is_some() {
        Err(ParamError::NotLive { key: key.into() })
    } else {
        Err(ParamError::UnknownKey { key: key.into() })
    }
}

fn item_at<'d>(document: &'d DocumentMut, key: &str) -> Option<&'d Item> {
    let mut item = document.as_item();
    for part in key.split('.') {
        item = item.as_table_like()?.get(part)?;
    }
    (!item.is_table_like()).then_some(item)
}

fn item_at_mut<'d>(document: &'d mut DocumentMut, key: &str) -> Option<&'d mut Item> {
    let mut item = document.as_item_mut();
    for part in key.split('.') {
        item = item.as_table_like_mut()?.get_mut(part)?;
    }
    (!item.is_table_like()).then_some(item)
}

fn document_of(config: &Config) -> DocumentMut {
    config.text.parse().expect("a loaded config's text parses")
}

/// A value as the file writes it, without its comment.
fn text_of(item: &Item) -> String {
    match item.as_value() {
        Some(v) => {
            let mut v = v.clone();
            v.decor_mut().clear();
            v.to_string().trim().to_string()
        }
        None => item.to_string().trim().to_string(),
    }
}

/// The value of live `key` in `config`, as the file writes it.
pub fn get(config: &Config, key: &str) -> Result<String, ParamError> {
    owner_of(key)?;
    let document = document_of(config);
    item_at(&document, key).map(text_of).ok_or_else(|| ParamError::UnknownKey { key: key.into() })
}

/// `value` (TOML text) read as the kind `old` holds: an integer where a float is kept is a
/// float; a number where an array of numbers is kept sets every element.
fn coerce(old: &Value, new: Value) -> Result<Value, String> {
    let float = |v: &Value| -> Option<f64> {
        match v {
            Value::Float(f) => Some(*f.value()),
            Value::Integer(i) => Some(*i.value() as f64),
            _ => None,
        }
    };
    match old {
        Value::Float(_) => float(&new).map(Value::from).ok_or_else(|| "not a number".into()),
        Value::Array(a) => {
            let n = a.len();
            let numbers: Vec<f64> = match &new {
                Value::Array(b) => b
                    .iter()
                    .map(float)
                    .collect::<Option<Vec<_>>>()
                    .ok_or_else(|| "not an array of numbers".to_string())?,
                v => vec![float(v).ok_or_else(|| "not a number or an array of numbers".to_string())?; n],
            };
            if numbers.len() != n {
                return Err(format!("{} values; the key holds {n} (or give one number for all)", numbers.len()));
            }
            Ok(Value::Array(numbers.into_iter().collect()))
        }
        _ => Ok(new),
    }
}

/// `config` with live `key` set to `value` (TOML text), checked as the config file is, and the
/// change's old and new values. On an error nothing changes.
pub fn set(config: &Config, key: &str, value: &str) -> Result<(Config, String, String), ParamError> {
    owner_of(key)?;
    let bad = |problem: String| ParamError::BadValue { key: key.into(), value: value.into(), problem };
    let parsed: DocumentMut =
        format!("v = {value}").parse().map_err(|_| bad("not a value (a number, or [a, b, c])".into()))?;
    let new = parsed
        .get("v")
        .and_then(Item::as_value)
        .cloned()
        .ok_or_else(|| bad("not a value (a number, or [a, b, c])".into()))?;
    let mut document = document_of(config);
    let item = item_at_mut(&mut document, key).ok_or_else(|| ParamError::UnknownKey { key: key.into() })?;
    let old = text_of(item);
    let old_value = item.as_value().cloned().ok_or_else(|| bad("the key holds no value".into()))?;
    let mut new = coerce(&old_value, new).map_err(bad)?;
    *new.decor_mut() = old_value.decor().clone();
    *item = Item::Value(new);
    let new_text = text_of(item);
    let checked = Config::parse(&document.to_string(), &config.file).map_err(|error| ParamError::Refused {
        key: key.into(),
        value: value.into(),
        error,
    })?;
    Ok((checked, old, new_text))
}

/// A launch file's `[[param]]`: at simulation time `at_s`, set `key` to `value`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScriptedParam {
    pub at_s: f64,
    pub key: String,
    /// TOML value text (`7.5`, `[20, 25, 20]`).
    pub value: String,
}

/// Check a script against `config`: every key live, every value accepted in turn, times in
/// order. The error names the entry (`param[i]`, from 0, as `command[i]`).
pub fn check_script(config: &Config, script: &[ScriptedParam]) -> Result<(), String> {
    let mut config = config.clone();
    let mut last = f64::NEG_INFINITY;
    for (n, p) in script.iter().enumerate() {
        if !p.at_s.is_finite() || p.at_s < 0.0 {
            return Err(format!("param[{n}]: at_s = {} is outside the allowed range [0, ∞) s", p.at_s));
        }
        if p.at_s < last {
            return Err(format!(
                "param[{n}]: at_s = {} comes before the previous entry's {last} s (list them in time order)",
                p.at_s
            ));
        }
        last = p.at_s;
        config = set(&config, &p.key, &p.value).map_err(|e| format!("param[{n}]: {e}"))?.0;
    }
    Ok(())
}

/// What a node does with its config values: the scripted changes due, the pending live ones,
/// and the config they leave. Each node owns one.
#[derive(Debug, Clone)]
pub struct NodeParams {
    owner: Owner,
    config: Config,
    /// Its owner's scripted changes not yet applied, in time order.
    script: std::collections::VecDeque<ScriptedParam>,
    /// Live changes accepted, applied at the next tick: (key, old, new).
    pending: Vec<(String, String, String)>,
    applied: Vec<ParamChange>,
    /// The config was taken over from a predecessor's log: the node takes it at its next tick.
    resumed: bool,
}

impl NodeParams {
    pub fn new(owner: Owner, config: &Config) -> Self {
        NodeParams {
            owner,
            config: config.clone(),
            script: Default::default(),
            pending: Vec::new(),
            applied: Vec::new(),
            resumed: false,
        }
    }

    /// Follow `script`'s entries for this owner (the others are the other nodes').
    pub fn set_script(&mut self, script: &[ScriptedParam]) {
        self.script = script.iter().filter(|p| owner_of(&p.key).ok() == Some(self.owner)).cloned().collect();
    }

    /// A restarted node: carry on with the changes its predecessor applied (`log`, the run's
    /// `params.log`; the other nodes' lines are left), and drop the scripted ones it applied
    /// already. Not logged again; the node takes the config at its next tick.
    pub fn resume(&mut self, log: &[ParamChange]) -> Result<(), ParamError> {
        for change in log.iter().filter(|c| c.owner == self.owner) {
            self.config = set(&self.config, &change.key, &change.new)?.0;
            if change.source == ChangeSource::Script {
                if let Some(k) = self.script.iter().position(|p| p.key == change.key) {
                    self.script.remove(k);
                }
            }
            self.resumed = true;
        }
        Ok(())
    }

    /// The config as it stands, pending live changes included.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Accept a live change: checked now, applied at the next tick ([`take_due`](Self::take_due)).
    pub fn set(&mut self, key: &str, value: &str) -> Result<(String, String), ParamError> {
        let owner = owner_of(key)?;
        if owner != self.owner {
            return Err(ParamError::NotMine { key: key.into(), owner, asked: self.owner });
        }
        let (config, old, new) = set(&self.config, key, value)?;
        self.config = config;
        self.pending.push((key.into(), old.clone(), new.clone()));
        Ok((old, new))
    }

    /// At the start of tick `tick` (simulation time `t`, s): the config to run it with, if it
    /// changed (pending live changes, scripted ones due). A scripted change its rules refuse is
    /// skipped and returned as an error beside.
    pub fn take_due(&mut self, tick: u64, t: f64) -> (Option<&Config>, Vec<ParamError>) {
        let mut errors = Vec::new();
        let mut changed = std::mem::take(&mut self.resumed);
        for (key, old, new) in self.pending.drain(..) {
            self.applied.push(ParamChange {
                tick,
                time_s: t,
                owner: self.owner,
                key,
                old,
                new,
                source: ChangeSource::Live,
            });
            changed = true;
        }
        while self.script.front().is_some_and(|p| p.at_s <= t + 1e-9) {
            let p = self.script.pop_front().expect("checked");
            match set(&self.config, &p.key, &p.value) {
                Ok((config, old, new)) => {
                    self.config = config;
                    self.applied.push(ParamChange {
                        tick,
                        time_s: t,
                        owner: self.owner,
                        key: p.key,
                        old,
                        new,
                        source: ChangeSource::Script,
                    });
                    changed = true;
                }
                Err(e) => errors.push(e),
            }
        }
        (changed.then_some(&self.config), errors)
    }

    /// The changes applied since the last call, oldest first.
    pub fn drain_applied(&mut self) -> std::vec::Drain<'_, ParamChange> {
        self.applied.drain(..)
    }
}

/// A node that takes live parameters (the estimator, planner and controller nodes).
pub trait Tunable {
    fn owner(&self) -> Owner;
    /// The config as it stands (accepted changes included).
    fn config(&self) -> &Config;
    /// Accept a change of one of its keys, applied at its next tick; the old and new values.
    fn set_param(&mut self, key: &str, value: &str) -> Result<(String, String), ParamError>;
    /// The changes applied since the last call.
    fn take_param_changes(&mut self) -> Vec<ParamChange>;
    /// A restarted node: carry on with the changes its predecessor applied ([`NodeParams::resume`]).
    fn resume_params(&mut self, log: &[ParamChange]) -> Result<(), ParamError>;
}

/// Append `changes` to `params.log` at `path`, one JSON line each, one write per line (the three
/// nodes append to the same file).
pub fn append_log(path: &std::path::Path, changes: &[ParamChange]) -> std::io::Result<()> {
    use std::io::Write;
    if changes.is_empty() {
        return Ok(());
    }
    let mut file = std::fs::OpenOptions::new().create(true).append(true).open(path)?;
    for c in changes {
        let line = serde_json::to_string(c).map_err(std::io::Error::other)? + "\n";
        file.write_all(line.as_bytes())?;
    }
    Ok(())
}

/// `params.log`'s changes (JSON lines), in tick order; a line that does not parse is an error
/// naming the file and the line.
pub fn read_log(path: &std::path::Path) -> Result<Vec<ParamChange>, String> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(format!("{}: {e}", path.display())),
    };
    let mut changes = Vec::new();
    for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        changes.push(
            serde_json::from_str::<ParamChange>(line)
                .map_err(|e| format!("{}: line {}: {e}", path.display(), n + 1))?,
        );
    }
    changes.sort_by_key(|c| c.tick);
    Ok(changes)
}

/// `config` with every change of `log` applied in order (the config at the end of a run).
pub fn apply_log(config: &Config, log: &[ParamChange]) -> Result<Config, ParamError> {
    let mut config = config.clone();
    for change in log {
        config = set(&config, &change.key, &change.new)?.0;
    }
    Ok(config)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn shipped() -> Config {
        Config::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadvtc.toml")).unwrap()
    }

    #[test]
    fn a_live_key_is_set_checked_by_the_file_rules_and_read_back() {
        let c = shipped();
        let (changed, old, new) = set(&c, "control.posture.kp", "7.5").unwrap();
        assert_eq!((old.as_str(), new.as_str()), ("6.0", "7.5"));
        assert_eq!(changed.posture.kp, 7.5);
        assert_eq!(get(&changed, "control.posture.kp").unwrap(), "7.5");
        // The comments of the file are kept.
        assert!(changed.text.contains("# VTC's posture loop"));
        // In the file's units: mm in, m inside.
        let (changed, ..) = set(&changed, "gait.step_length_mm", "40").unwrap();
        assert!((changed.gait.step_length - 0.040).abs() < 1e-12);
        // One number for an array key sets every element; an array sets each.
        let (changed, _, new) = set(&changed, "control.vtc.kp", "25").unwrap();
        assert_eq!((changed.vtc.kp, new.as_str()), ([25.0; 3], "[25.0, 25.0, 25.0]"));
        let (changed, ..) = set(&changed, "control.vtc.kd", "[0.3, 0.4, 0.5]").unwrap();
        assert_eq!(changed.vtc.kd, [0.3, 0.4, 0.5]);
    }

    #[test]
    fn a_bad_key_or_value_is_refused_with_the_range_and_nothing_changes() {
        let c = shipped();
        let e = set(&c, "control.posture.kp", "200").unwrap_err().to_string();
        assert_eq!(
            e,
            "control.posture.kp = 200: value 200 is outside the allowed range [0, 100] rad/rad; nothing changed"
        );
        assert!(set(&c, "control.posture.kp", "fast").unwrap_err().to_string().contains("not a value"));
        assert!(set(&c, "control.vtc.kp", "[1, 2]").unwrap_err().to_string().contains("2 values; the key holds 3"));
        assert!(matches!(set(&c, "control.rate_hz", "500"), Err(ParamError::NotLive { .. })));
        assert!(set(&c, "control.posture.kq", "1").unwrap_err().to_string().contains("no such key"));
        let mut node = NodeParams::new(Owner::Controller, &c);
        assert_eq!(
            node.set("control.posture.kp", "7").unwrap_err().to_string(),
            "control.posture.kp belongs to the planner, not the controller"
        );
        assert_eq!(node.config(), &c);
    }

    #[test]
    fn changes_take_effect_at_the_next_tick_and_scripts_at_their_time() {
        let c = shipped();
        let mut node = NodeParams::new(Owner::Planner, &c);
        node.set_script(&[
            ScriptedParam { at_s: 0.5, key: "control.posture.ki".into(), value: "20".into() },
            ScriptedParam { at_s: 0.6, key: "estimator.kp".into(), value: "1".into() },
        ]);
        node.set("control.posture.kp", "7.5").unwrap();
        let (config, errors) = node.take_due(3, 0.003);
        assert!(errors.is_empty() && config.unwrap().posture.kp == 7.5);
        assert!(node.take_due(4, 0.004).0.is_none());
        assert_eq!(node.take_due(500, 0.5).0.unwrap().posture.ki, 20.0);
        let log: Vec<_> = node.drain_applied().collect();
        assert_eq!(log.len(), 2, "the estimator's entry is not the planner's");
        assert_eq!(
            (log[0].tick, log[0].source, log[1].tick, log[1].source),
            (3, ChangeSource::Live, 500, ChangeSource::Script)
        );
        let line = serde_json::to_string(&log[1]).unwrap();
        assert!(line.contains("\"node\":\"planner\"") && line.contains("\"key\":\"control.posture.ki\""), "{line}");
        assert_eq!(apply_log(&c, &log).unwrap().posture, node.config().posture);
    }

    #[test]
    fn a_restarted_node_carries_on_with_what_its_predecessor_applied() {
        let c = shipped();
        let script = [
            ScriptedParam { at_s: 1.0, key: "control.posture.ki".into(), value: "20".into() },
            ScriptedParam { at_s: 5.0, key: "control.posture.ki".into(), value: "25".into() },
        ];
        let mut before = NodeParams::new(Owner::Planner, &c);
        before.set_script(&script);
        before.set("control.posture.kp", "7.5").unwrap();
        before.take_due(1000, 1.0);
        let mut log: Vec<ParamChange> = before.drain_applied().collect();
        log.push(ParamChange {
            tick: 1200,
            time_s: 1.2,
            owner: Owner::Estimator,
            key: "estimator.kp".into(),
            old: "0.5".into(),
            new: "1.0".into(),
            source: ChangeSource::Live,
        });
        // The process dies; its successor starts from the start config and the log.
        let mut after = NodeParams::new(Owner::Planner, &c);
        after.set_script(&script);
        after.resume(&log).unwrap();
        let (config, _) = after.take_due(3000, 3.0);
        let config = config.expect("taken at the first tick");
        assert_eq!((config.posture.kp, config.posture.ki, config.estimator.kp), (7.5, 20.0, 0.5));
        assert!(after.drain_applied().next().is_none(), "not logged again");
        // The scripted change still to come comes; the one applied before does not come again.
        assert!(after.take_due(4000, 4.0).0.is_none());
        assert_eq!(after.take_due(5000, 5.0).0.unwrap().posture.ki, 25.0);
    }

    #[test]
    fn a_script_is_checked_entry_by_entry() {
        let c = shipped();
        let ok = [ScriptedParam { at_s: 1.0, key: "estimator.kp".into(), value: "1".into() }];
        assert!(check_script(&c, &ok).is_ok());
        let bad = [ok[0].clone(), ScriptedParam { at_s: 0.5, key: "estimator.kp".into(), value: "2".into() }];
        assert!(check_script(&c, &bad).unwrap_err().starts_with("param[1]: at_s = 0.5 comes before"));
        let bad = [ScriptedParam { at_s: 1.0, key: "estimator.kp".into(), value: "-1".into() }];
        assert!(check_script(&c, &bad)
            .unwrap_err()
            .contains("param[0]: estimator.kp = -1: value -1 is outside the allowed range [0, 100]"));
    }
}
