//! `quadvtc bench --against FILE`: does each figure hold on a second run? Every figure of this
//! run's rows is set beside the same row's (same case, same placement) in an earlier run's
//! `bench.json`, as the change of its median; a figure holds within ±[`HOLDS_WITHIN_PCT`], or,
//! for a time in µs, within [`RESOLUTION_US`].

use anyhow::{bail, Context, Result};
use serde::Serialize;
use std::path::Path;

/// How far a median may move between two runs and still hold, %.
pub const HOLDS_WITHIN_PCT: f64 = 15.0;

/// A time (a figure in µs) that moved by no more than this still holds, whatever the per cent:
/// the stack's latency histograms have 1-µs bins, so a 1.5-µs stage that reads 2.5 µs on the
/// next run has moved by one bin, not by 67 %.
pub const RESOLUTION_US: f64 = 1.0;

/// Figures that are settings of the case, not measurements.
const SETTINGS: [&str; 2] = ["rounds", "solver_iterations"];

/// An earlier run's `bench.json`, read before anything is measured so that a bad file costs
/// nothing.
#[derive(Debug, Clone)]
pub struct Earlier {
    pub file: std::path::PathBuf,
    report: serde_json::Value,
}

impl Earlier {
    pub fn read(file: &Path) -> Result<Earlier> {
        let text =
            std::fs::read_to_string(file).with_context(|| format!("--against {}: cannot read it", file.display()))?;
        let report: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("--against {}: not JSON", file.display()))?;
        if !report["rows"].is_array() {
            bail!("--against {}: not a bench.json (it has no `rows` array)", file.display());
        }
        Ok(Earlier { file: file.to_path_buf(), report })
    }

    /// The CPU model the earlier run recorded.
    pub fn cpu_model(&self) -> &str {
        self.report["machine"]["cpu_model"].as_str().unwrap_or("unknown")
    }
}

/// One figure of one row, then and now.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Change {
    /// The row's case; an indented row (a detail of the row above it, e.g. "where it goes") is
    /// named after that row too, `parent › detail`.
    pub case: String,
    /// The row's index in this run's `rows` and in the earlier run's.
    pub now_row: usize,
    pub then_row: usize,
    pub layout: String,
    pub figure: String,
    pub then: f64,
    pub now: f64,
    /// (now − then) / |then|, %.
    pub change_pct: f64,
    pub holds: bool,
}

/// A figure's value: a spread's median, or a plain number.
fn value_of(v: &serde_json::Value) -> Option<f64> {
    v.get("median").and_then(|m| m.as_f64()).or_else(|| v.as_f64()).filter(|x| x.is_finite())
}

/// Each row's name and placement: an indented row's case (the details printed under a row,
/// whose cases repeat from one row to the next) is prefixed with the row above it.
fn keyed(rows: &[serde_json::Value]) -> Vec<(String, &str)> {
    let mut parent = String::new();
    rows.iter()
        .map(|r| {
            let case = r["case"].as_str().unwrap_or("");
            let key = if case.starts_with(' ') {
                format!("{parent} › {}", case.trim())
            } else {
                parent = case.to_string();
                case.to_string()
            };
            (key, r["layout"].as_str().unwrap_or(""))
        })
        .collect()
}

/// Each figure of `now_rows` (rows as `bench.json` writes them) beside the same row's figure in
/// `earlier`; rows or figures only one of the runs has are left out.
pub fn compare(now_rows: &[serde_json::Value], earlier: &Earlier) -> Vec<Change> {
    let then_rows = earlier.report["rows"].as_array().map(Vec::as_slice).unwrap_or(&[]);
    let then_keys = keyed(then_rows);
    let mut changes = Vec::new();
    for (now_row, (row, (case, layout))) in now_rows.iter().zip(keyed(now_rows)).enumerate() {
        let Some(then_row) = then_keys.iter().position(|k| k.0 == case && k.1 == layout) else { continue };
        let Some(figures) = row["figures"].as_object() else { continue };
        for (figure, value) in figures {
            if SETTINGS.contains(&figure.as_str()) {
                continue;
            }
            let (Some(now), Some(then)) = (value_of(value), value_of(&then_rows[then_row]["figures"][figure])) else {
                continue;
            };
            let change_pct = if then == 0.0 {
                if now == 0.0 {
                    0.0
                } else {
                    f64::INFINITY
                }
            } else {
                100.0 * (now - then) / then.abs()
            };
            let holds = change_pct.abs() <= HOLDS_WITHIN_PCT
                || (figure.ends_with("_us") && (now - then).abs() <= RESOLUTION_US);
            changes.push(Change {
                case: case.clone(),
                now_row,
                then_row,
                layout: layout.to_string(),
                figure: figure.clone(),
                then,
                now,
                change_pct,
                holds,
            });
        }
    }
    changes
}

/// The comparison as the table prints it: a summary line, then every figure that moved.
pub fn print(changes: &[Change], earlier: &Earlier, cpu_model: &str) {
    let moved: Vec<&Change> = changes.iter().filter(|c| !c.holds).collect();
    println!(
        "against {} ({}): {} of {} figures hold within ±{HOLDS_WITHIN_PCT:.0} % of that run's medians (times: or within {RESOLUTION_US} µs), {} moved",
        earlier.file.display(),
        earlier.cpu_model(),
        changes.len() - moved.len(),
        changes.len(),
        moved.len()
    );
    if earlier.cpu_model() != cpu_model {
        println!("  (that run was on another CPU model; this one is {cpu_model})");
    }
    let (cw, fw) = (
        moved.iter().map(|c| c.case.chars().count()).max().unwrap_or(0),
        moved.iter().map(|c| c.figure.chars().count()).max().unwrap_or(0),
    );
    for c in moved {
        println!(
            "  moved: {:<cw$}  {:<fw$}  {:.4} -> {:.4} ({:+.1} %)  [{}]",
            c.case, c.figure, c.then, c.now, c.change_pct, c.layout
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn earlier(rows: serde_json::Value) -> Earlier {
        Earlier { file: "then/bench.json".into(), report: json!({ "machine": { "cpu_model": "X" }, "rows": rows }) }
    }

    #[test]
    fn medians_and_plain_figures_of_the_same_row_are_compared() {
        let then = earlier(json!([
            { "case": "lockstep", "layout": "CPU 0", "figures": { "wall_s": { "median": 2.0, "min": 1.9 }, "ratio": 1.5 } },
            { "case": "hop", "layout": "same core", "figures": { "p50_us": { "median": 10.0 }, "rounds": 200 } },
            { "case": "hop", "layout": "different cores", "figures": { "p50_us": { "median": 40.0 } } },
        ]));
        let now = [
            json!({ "case": "lockstep", "layout": "CPU 0", "figures": { "wall_s": { "median": 2.2 }, "ratio": 1.2 } }),
            json!({ "case": "hop", "layout": "same core", "figures": { "p50_us": { "median": 10.5 }, "rounds": 20000 } }),
            json!({ "case": "hop", "layout": "CPU 1", "figures": { "p50_us": { "median": 99.0 } } }),
            json!({ "case": "new case", "layout": "CPU 0", "figures": { "x": 1.0 } }),
        ];
        let changes = compare(&now, &then);
        let by = |case: &str, figure: &str| changes.iter().find(|c| c.case == case && c.figure == figure).cloned();
        let wall = by("lockstep", "wall_s").unwrap();
        assert!((wall.change_pct - 10.0).abs() < 1e-9 && wall.holds, "{wall:?}");
        let ratio = by("lockstep", "ratio").unwrap();
        assert!((ratio.change_pct + 20.0).abs() < 1e-9 && !ratio.holds, "{ratio:?}");
        assert!(by("hop", "p50_us").is_some_and(|c| (c.change_pct - 5.0).abs() < 1e-9));
        // A setting is not a figure; another placement or a case only one run has is not compared.
        assert!(by("hop", "rounds").is_none());
        assert_eq!(changes.len(), 3, "{changes:?}");
    }

    #[test]
    fn a_detail_row_is_compared_with_the_same_detail_of_the_same_row() {
        // The earlier run had only the real-time case; this one has the lockstep case first,
        // whose detail row has the same name and placement.
        let then = earlier(json!([
            { "case": "real time", "layout": "CPU 0", "figures": { "p50_us": { "median": 150.0 } } },
            { "case": "  where it goes", "layout": "CPU 0", "figures": { "to_estimator_p50_us": 36.0 } },
        ]));
        let now = [
            json!({ "case": "lockstep", "layout": "CPU 0", "figures": { "wall_s": { "median": 2.0 } } }),
            json!({ "case": "  where it goes", "layout": "CPU 0", "figures": { "to_estimator_p50_us": 18.0 } }),
            json!({ "case": "real time", "layout": "CPU 0", "figures": { "p50_us": { "median": 150.0 } } }),
            json!({ "case": "  where it goes", "layout": "CPU 0", "figures": { "to_estimator_p50_us": 37.0 } }),
        ];
        let changes = compare(&now, &then);
        assert_eq!(changes.len(), 2, "{changes:?}");
        let detail = &changes[1];
        assert_eq!((detail.case.as_str(), detail.now_row, detail.then_row), ("real time › where it goes", 3, 1));
        assert!((detail.then - 36.0).abs() < 1e-12 && (detail.now - 37.0).abs() < 1e-12 && detail.holds, "{detail:?}");
    }

    #[test]
    fn a_time_that_moved_by_one_histogram_bin_holds_and_other_figures_do_not_get_that_floor() {
        let then = earlier(json!([
            { "case": "  where it goes", "layout": "CPU 0", "figures": { "controller_p50_us": 1.5, "planner_p50_us": 6.5, "ratio": 1.5 } },
        ]));
        let now = [
            json!({ "case": "  where it goes", "layout": "CPU 0", "figures": { "controller_p50_us": 2.5, "planner_p50_us": 8.0, "ratio": 2.5 } }),
        ];
        let changes = compare(&now, &then);
        let holds = |figure: &str| changes.iter().find(|c| c.figure == figure).unwrap().holds;
        assert!(holds("controller_p50_us"), "+1 µs, one bin: {changes:?}");
        assert!(!holds("planner_p50_us"), "+1.5 µs and +23 %: {changes:?}");
        assert!(!holds("ratio"), "+1 is not a time: {changes:?}");
    }

    #[test]
    fn a_file_that_is_not_a_bench_json_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("none.json");
        assert!(Earlier::read(&missing).unwrap_err().to_string().contains("none.json: cannot read it"));
        let other = dir.path().join("summary.json");
        std::fs::write(&other, "{\"fell\": false}").unwrap();
        assert!(Earlier::read(&other).unwrap_err().to_string().contains("summary.json: not a bench.json"));
        std::fs::write(&other, "{ truncated").unwrap();
        assert!(Earlier::read(&other).unwrap_err().to_string().contains("summary.json: not JSON"));
    }
}
