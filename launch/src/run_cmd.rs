//! `quadvtc run`: the stack once, twice (`--compare`: VTC against OLC, one recording with both)
//! or in one process (`--in-process`), printing the summary.

use crate::run;
use anyhow::Result;
use std::path::PathBuf;

/// `quadvtc run` with its request resolved from the command line.
pub fn run_command(request: &run::RunRequest, compare: bool, in_process: bool) -> Result<()> {
    run::check_bridge(request)?;
    if in_process {
        let result = crate::in_process::run_in_process(request)?;
        print_summary(&result.summary);
        eprintln!("quadvtc run: wrote {}", result.dir.join("summary.json").display());
        return check_physics(&result.summary, "");
    }
    run_stack(request, compare)
}

fn print_summary(summary: &serde_json::Value) {
    println!("{}", serde_json::to_string_pretty(summary).unwrap_or_default());
}

pub fn run_stack(request: &run::RunRequest, compare: bool) -> Result<()> {
    if !compare {
        let result = run::run_once(request, None, None, None)?;
        print_summary(&result.summary);
        eprintln!("quadvtc run: wrote {}", result.dir.join("summary.json").display());
        if !result.failures.is_empty() {
            anyhow::bail!("the run failed: {}", result.failures.join("; "));
        }
        return check_physics(&result.summary, "");
    }
    let dir =
        request.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(format!("compare-{}", std::process::id())));
    let mut summaries = Vec::new();
    let recording_id = format!("quadvtc-compare-{}", std::process::id());
    for kind in [quadvtc_ipc::ControllerKind::VTC, quadvtc_ipc::ControllerKind::OLC] {
        let join = run::ViewerJoin { recording_id: recording_id.clone(), prefix: kind.to_string() };
        let result = run::run_once(request, Some(kind), Some(dir.join(kind.to_string())), Some(&join))?;
        if !result.failures.is_empty() {
            anyhow::bail!("the {kind} run failed: {}", result.failures.join("; "));
        }
        summaries.push(result.summary);
    }
    let ratio = |key: &str| {
        let (v, o) = (summaries[0][key].as_f64().unwrap_or(f64::NAN), summaries[1][key].as_f64().unwrap_or(f64::NAN));
        serde_json::json!(v.abs() / o.abs())
    };
    let comparison = serde_json::json!({
        "vtc": summaries[0],
        "olc": summaries[1],
        "vtc_over_olc": {
            "pitch_p2p": ratio("pitch_p2p_deg"),
            "roll_p2p": ratio("roll_p2p_deg"),
            "yaw_drift_abs": ratio("yaw_drift_deg"),
        },
    });
    std::fs::write(dir.join("comparison.json"), serde_json::to_string_pretty(&comparison)? + "\n")?;
    // One recording with both runs (same recording id, entity prefixes vtc/ and olc/). Byte
    // concatenation breaks the files' footers; rerun's own `rrd merge` writes a valid one.
    let (vtc_rrd, olc_rrd) = (dir.join("vtc/run.rrd"), dir.join("olc/run.rrd"));
    if vtc_rrd.exists() && olc_rrd.exists() {
        let scratch = std::env::temp_dir().join("quadvtc-rerun-cli");
        let merged = std::process::Command::new("rerun")
            .args(["rrd", "merge"])
            .args(recording_segments(&vtc_rrd))
            .args(recording_segments(&olc_rrd))
            .arg("-o")
            .arg(dir.join("compare.rrd"))
            .env("CI", "1")
            .env("XDG_CONFIG_HOME", &scratch)
            .env("XDG_DATA_HOME", &scratch)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status();
        match merged {
            Ok(status) if status.success() => eprintln!("quadvtc run: wrote {} (VTC beside OLC)", dir.join("compare.rrd").display()),
            _ => eprintln!(
                "quadvtc run: no compare.rrd (needs the rerun CLI: scripts/install-rerun-cli.sh); open both runs together with: rerun {} {}",
                dir.join("vtc/run*.rrd").display(),
                dir.join("olc/run*.rrd").display()
            ),
        }
    }
    print_summary(&comparison);
    eprintln!("quadvtc run: wrote {}", dir.join("comparison.json").display());
    check_physics(&summaries[0], "the vtc run: ")?;
    check_physics(&summaries[1], "the olc run: ")
}

/// An error, after the summary is written, when the engine's world stopped being physical
/// before the robot fell: the figures after that moment are the solver's, not the robot's. After
/// a fall (the run goes on, crouched) it is a warning: the fall is already the run's result.
fn check_physics(summary: &serde_json::Value, which: &str) -> Result<()> {
    let health = &summary["physics_health"];
    let Some(at) = health["diverged_at_s"].as_f64() else { return Ok(()) };
    let what = format!(
        "{which}the simulation ({}) diverged at {at:.3} s: {}",
        summary["engine"].as_str().unwrap_or("?"),
        health["diverged_because"].as_str().unwrap_or("")
    );
    match summary["world"]["ground"]["fell_at_s"].as_f64() {
        Some(fell) if fell <= at => {
            eprintln!("quadvtc run: warning: {what}, after the robot fell at {fell:.3} s");
            Ok(())
        }
        _ => anyhow::bail!(
            "{what}. The figures after it are not physical; a different physics.solver_iterations or physics.engine may hold (docs/engines.md, \"When a simulation diverges\")"
        ),
    }
}

/// A recording and the segments the viewer wrote after it (`run.rrd`, `run-2.rrd`, ...), in order.
fn recording_segments(first: &std::path::Path) -> Vec<PathBuf> {
    let mut files = vec![first.to_path_buf()];
    for k in 2.. {
        let next = quadvtc_ipc::recording_file(first, k);
        if !next.exists() {
            break;
        }
        files.push(next);
    }
    files
}
