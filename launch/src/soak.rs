//! `quadvtc soak --minutes N`: the real-time stack with the viewer saving, placed on the CPUs its
//! launch file names, for N minutes; then the verdict on what a long run must not do.
//!
//! Criteria: no sequence gap on the control path; deadline misses ≤ 0.1 % of ticks;
//! every process's resident memory flat (the last sample within 5 % of the first one after the
//! warm-up); no iceoryx2 file of the run left after exit, none left by the processes; every
//! recording file complete. `--hog` runs it beside a busy loop (on the viewer's CPU, or
//! unpinned). Latency (Sensors → Command) p50, p99,
//! p99.9 and max are reported beside them. Writes DIR/soak.json and DIR/soak.md.

use crate::launch_file::{load_launch_file, placement};
use crate::run::{run_once, RunRequest};
use anyhow::{anyhow, Context, Result};
use quadvtc_shared::data::stats::{self, PhysicsStats};
use quadvtc_shared::run::options::{Clock, ViewerMode};
use std::path::Path;
use std::time::Duration;

/// Largest share of ticks that may miss their deadline.
pub const MAX_MISS_FRACTION: f64 = 0.001;
/// Largest growth of a process's RSS from the end of the warm-up to the end.
pub const MAX_RSS_GROWTH: f64 = 0.05;

/// One process's memory over the soak.
#[derive(Debug, Clone, PartialEq)]
pub struct RssTrend {
    pub name: String,
    pub pid: u32,
    pub samples: usize,
    /// The first sample at or after the warm-up, KiB.
    pub after_warmup_kib: u64,
    pub final_kib: u64,
    pub peak_kib: u64,
}

impl RssTrend {
    /// (final − after warm-up) / after warm-up.
    pub fn growth(&self) -> f64 {
        (self.final_kib as f64 - self.after_warmup_kib as f64) / (self.after_warmup_kib as f64).max(1.0)
    }
}

/// Per-process memory trends from `rss.csv` (time_s, name, pid, rss_kib); a restarted process
/// is judged by its last incarnation.
pub fn rss_trends(csv: &str, warmup_s: f64) -> Result<Vec<RssTrend>> {
    let mut rows: Vec<(f64, String, u32, u64)> = Vec::new();
    for (i, line) in csv.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let bad = || anyhow!("rss.csv line {}: '{line}' is not time_s,name,pid,rss_kib", i + 1);
        if f.len() != 4 {
            return Err(bad());
        }
        rows.push((
            f[0].parse().map_err(|_| bad())?,
            f[1].to_string(),
            f[2].parse().map_err(|_| bad())?,
            f[3].parse().map_err(|_| bad())?,
        ));
    }
    let mut names: Vec<String> = Vec::new();
    for r in &rows {
        if !names.contains(&r.1) {
            names.push(r.1.clone());
        }
    }
    let mut trends = Vec::new();
    for name in names {
        let pid = rows.iter().rev().find(|r| r.1 == name).map(|r| r.2).unwrap_or(0);
        let mine: Vec<&(f64, String, u32, u64)> = rows.iter().filter(|r| r.1 == name && r.2 == pid).collect();
        let after = mine.iter().find(|r| r.0 >= warmup_s).or(mine.last()).map(|r| r.3).unwrap_or(0);
        trends.push(RssTrend {
            name,
            pid,
            samples: mine.len(),
            after_warmup_kib: after,
            final_kib: mine.last().map(|r| r.3).unwrap_or(0),
            peak_kib: mine.iter().map(|r| r.3).max().unwrap_or(0),
        });
    }
    Ok(trends)
}

/// Where `--hog` puts its busy loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Hog {
    /// Pinned to the CPUs the launch file gives the viewer.
    ViewerCpu,
    /// Wherever the kernel puts it.
    Unpinned,
}

/// A busy loop in a process of its own (`sh`), at normal priority; killed when dropped.
struct HogProcess {
    child: std::process::Child,
    cpus: Vec<usize>,
}

impl HogProcess {
    fn start(cpus: Vec<usize>) -> Result<HogProcess> {
        use std::os::unix::process::CommandExt;
        let mut command = std::process::Command::new("sh");
        command.args(["-c", "while :; do :; done"]).stdin(std::process::Stdio::null());
        if !cpus.is_empty() {
            let pinned = cpus.clone();
            // SAFETY: after the fork only sched_setaffinity, an async-signal-safe system call.
            unsafe {
                command.pre_exec(move || {
                    let mut set: libc::cpu_set_t = std::mem::zeroed();
                    for &cpu in &pinned {
                        libc::CPU_SET(cpu, &mut set);
                    }
                    if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
                        return Err(std::io::Error::last_os_error());
                    }
                    Ok(())
                });
            }
        }
        let child = command.spawn().context("cannot start the CPU hog (sh)")?;
        Ok(HogProcess { child, cpus })
    }
}

impl Drop for HogProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Time the hypervisor gave each CPU to someone else so far (`steal` in /proc/stat), s: a VM's
/// stalls that no process of the stack can cause or avoid.
fn steal_s() -> Vec<f64> {
    // SAFETY: sysconf has no preconditions.
    let tick = unsafe { libc::sysconf(libc::_SC_CLK_TCK) }.max(1) as f64;
    let stat = std::fs::read_to_string("/proc/stat").unwrap_or_default();
    stat.lines()
        .filter(|l| l.starts_with("cpu") && l.as_bytes().get(3).is_some_and(u8::is_ascii_digit))
        .map(|l| l.split_whitespace().nth(8).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0) / tick)
        .collect()
}

/// Run the soak; returns whether every criterion held.
pub fn soak(base: &RunRequest, minutes: f64, out: &Path, viewer: &ViewerMode, hog: Option<Hog>) -> Result<bool> {
    if !(minutes.is_finite() && minutes > 0.0 && minutes <= 60.0) {
        return Err(anyhow!("--minutes {minutes} is outside the allowed range (0, 60]"));
    }
    let launch = load_launch_file(&base.launch)?;
    let layout = placement(&launch);
    let hog_process = match hog {
        None => None,
        Some(Hog::Unpinned) => Some(HogProcess::start(Vec::new())?),
        Some(Hog::ViewerCpu) => {
            let cpus = launch
                .process
                .iter()
                .find(|p| p.role() == quadvtc_shared::run::options::Role::Viewer)
                .map(|p| p.cpus.clone())
                .unwrap_or_default();
            if cpus.is_empty() {
                return Err(anyhow!("--hog viewer-cpu: {} gives the viewer no CPUs of its own (`cpus` of its [[process]]); use --hog unpinned", base.launch.display()));
            }
            Some(HogProcess::start(cpus)?)
        }
    };
    let hog_said = match &hog_process {
        None => "none".to_string(),
        Some(h) if h.cpus.is_empty() => format!("a busy loop (pid {}), unpinned", h.child.id()),
        Some(h) => format!("a busy loop (pid {}) on CPU {}", h.child.id(), crate::launch_file::cpu_list(&h.cpus)),
    };
    let duration = minutes * 60.0;
    // Warm-up: the first tenth of the run, at least 40 s, at most 60 s (and at most half the
    // run): start-up allocations, and the viewer's first recording file closing at 30 s, when
    // rerun's file sink takes a one-time step of about 30 MB (later files reuse it).
    let warmup_s = (duration / 10.0).clamp(40.0, 60.0).min(duration / 2.0);
    let sample_every = Duration::from_secs_f64((duration / 100.0).clamp(1.0, 5.0));
    eprintln!(
        "quadvtc soak: {minutes} min real time, viewer {viewer}, {layout}, RSS every {:.0} s",
        sample_every.as_secs_f64()
    );
    let request = RunRequest {
        clock: Some(Clock::Realtime),
        duration: Some(duration),
        out: Some(out.to_path_buf()),
        viewer: Some(viewer.clone()),
        rss_every: Some(sample_every),
        // ~1.3 MB per simulated second (780 MB in 10 min): the soak measures the stack, not a disk.
        record: Some(false),
        ..base.clone()
    };
    let steal_before = steal_s();
    let result = run_once(&request, None, None, None)?;
    drop(hog_process);
    let steal: Vec<f64> = steal_s().iter().zip(&steal_before).map(|(after, before)| after - before).collect();
    let s = &result.summary;
    let physics =
        stats::read::<PhysicsStats>(out)?.ok_or_else(|| anyhow!("{}: physics wrote no stats", out.display()))?;
    let ticks = s["sim_ticks"].as_u64().unwrap_or(0);
    let missed = s["missed_ticks"].as_u64().unwrap_or(0);
    let late = physics.late_ticks;
    let miss_fraction = missed as f64 / ticks.max(1) as f64;
    let seq_gaps = s["seq_gaps"].as_u64().unwrap_or(u64::MAX);
    let rss_csv = std::fs::read_to_string(out.join("rss.csv")).context("rss.csv")?;
    let trends = rss_trends(&rss_csv, warmup_s)?;
    // iceoryx2 keeps, by design, its root directory (empty) and one global management segment per
    // configuration; anything else a process left behind is a leak.
    let root = quadvtc_ipc::run_root(&result.run_id).display().to_string();
    let leaked: Vec<&String> =
        result.resources_removed.iter().filter(|f| !f.ends_with(".global_mgmt") && **f != root).collect();
    // Every recording file the viewer wrote must be complete (footer included): `rerun rrd
    // verify` where the CLI is installed, else the footer's presence read from the file.
    let recordings: Vec<(String, Result<(), String>)> = match viewer {
        ViewerMode::Save => quadvtc_shared::run::rerun_cli::recording_files(out)
            .iter()
            .map(|f| (f.display().to_string(), quadvtc_shared::run::rerun_cli::verify(f)))
            .collect(),
        _ => Vec::new(),
    };
    let bad_recordings: Vec<String> =
        recordings.iter().filter_map(|(f, r)| r.as_ref().err().map(|e| format!("{f}: {e}"))).collect();
    let viewer_stats = stats::read::<quadvtc_shared::data::stats::ViewerStats>(out).ok().flatten();
    let viewer_dropped = viewer_stats.as_ref().map(|v| v.dropped);

    let checks = [
        ("sequence gaps on the control path", seq_gaps == 0, format!("{seq_gaps}")),
        (
            "deadline misses ≤ 0.1 %",
            miss_fraction <= MAX_MISS_FRACTION,
            format!("{missed} of {ticks} ({:.3} %), late {late}", miss_fraction * 100.0),
        ),
        (
            "RSS flat (final within 5 % of after warm-up)",
            !trends.is_empty() && trends.iter().all(|t| t.growth() <= MAX_RSS_GROWTH),
            trends.iter().map(|t| format!("{} {:+.1} %", t.name, t.growth() * 100.0)).collect::<Vec<_>>().join(", "),
        ),
        (
            "iceoryx2 files left after exit",
            result.resources_left.is_empty(),
            format!("{}", result.resources_left.len()),
        ),
        (
            "iceoryx2 files leaked by the processes",
            leaked.is_empty(),
            format!("{} (besides iceoryx2's empty root directory and global management segment)", leaked.len()),
        ),
        ("no service failed", result.failures.is_empty(), result.failures.join("; ")),
        (
            "every recording file complete",
            bad_recordings.is_empty() && (*viewer != ViewerMode::Save || !recordings.is_empty()),
            if bad_recordings.is_empty() {
                format!("{} file(s), each verified by `rerun rrd verify`", recordings.len())
            } else {
                bad_recordings.join("; ")
            },
        ),
        ("the robot stood", s["fell"] == false, format!("fell: {}", s["fell"])),
    ];
    let passed = checks.iter().all(|c| c.1);
    let latency = physics.latency_us;
    let mut md = format!(
        "# Soak: {minutes} min, real time, viewer {viewer}\n\n{layout}\n\nCPU hog: {hog_said}\n\nrun id {}, {} ticks, wall {:.1} s\n\n\
         Sensors → Command latency: p50 {} µs, p99 {} µs, p99.9 {} µs, max {} µs\n\n| criterion | holds | measured |\n|---|---|---|\n",
        result.run_id, ticks, s["wall_s"].as_f64().unwrap_or(0.0), latency.p50, latency.p99, latency.p999, latency.max
    );
    for (what, ok, measured) in &checks {
        md += &format!("| {what} | {} | {measured} |\n", if *ok { "yes" } else { "**no**" });
    }
    md += &format!("\n| process | pid | samples | RSS after warm-up ({warmup_s:.0} s), KiB | final, KiB | peak, KiB | growth |\n|---|---|---|---|---|---|---|\n");
    for t in &trends {
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | {:+.2} % |\n",
            t.name,
            t.pid,
            t.samples,
            t.after_warmup_kib,
            t.final_kib,
            t.peak_kib,
            t.growth() * 100.0
        );
    }
    md += &format!(
        "\nsafe mode: {}\n\nviewer drops (samples it never logged; allowed, counted): {}\n\n\
         the host: physics's schedule slipped {} times ({:.2} s in all; a tick started more than 10 periods late), \
         and the hypervisor took {} from this VM (steal time, per CPU)\n",
        serde_json::to_string(&s["safe_mode"]).unwrap_or_default(),
        viewer_dropped
            .as_ref()
            .map(|d| serde_json::to_string(d).unwrap_or_default())
            .unwrap_or_else(|| "no viewer stats".into()),
        physics.schedule_slips,
        physics.slipped_s,
        steal.iter().enumerate().map(|(cpu, s)| format!("CPU {cpu} {s:.2} s")).collect::<Vec<_>>().join(", ")
    );
    let json = serde_json::json!({
        "minutes": minutes,
        "viewer": viewer,
        "placement": layout,
        "hog": hog_said,
        "schedule_slips": physics.schedule_slips,
        "slipped_s": physics.slipped_s,
        "steal_s": steal,
        "recordings": recordings.iter().map(|(f, r)| serde_json::json!({ "file": f, "verified": r.is_ok(), "error": r.as_ref().err() })).collect::<Vec<_>>(),
        "viewer_dropped": viewer_dropped,
        "run_id": result.run_id,
        "sim_ticks": ticks,
        "missed_ticks": missed,
        "late_ticks": late,
        "miss_fraction": miss_fraction,
        "seq_gaps": seq_gaps,
        "latency_us": latency,
        "warmup_s": warmup_s,
        "rss": trends.iter().map(|t| serde_json::json!({
            "name": t.name, "pid": t.pid, "samples": t.samples, "after_warmup_kib": t.after_warmup_kib,
            "final_kib": t.final_kib, "peak_kib": t.peak_kib, "growth": t.growth(),
        })).collect::<Vec<_>>(),
        "resources_removed_by_launcher": result.resources_removed,
        "resources_left": result.resources_left,
        "safe_mode": s["safe_mode"],
        "failures": result.failures,
        "checks": checks.iter().map(|c| serde_json::json!({ "criterion": c.0, "holds": c.1, "measured": c.2 })).collect::<Vec<_>>(),
        "passed": passed,
    });
    std::fs::write(out.join("soak.json"), serde_json::to_string_pretty(&json)? + "\n").context("soak.json")?;
    std::fs::write(out.join("soak.md"), &md).context("soak.md")?;
    println!("{md}");
    println!(
        "quadvtc soak: {} -> {}",
        if passed { "every criterion holds" } else { "a criterion failed" },
        out.join("soak.md").display()
    );
    Ok(passed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trends_take_the_first_sample_after_warm_up_and_the_last_incarnation() {
        let csv = "time_s,name,pid,rss_kib\n0.0,physics,10,5000\n10.0,physics,10,9000\n20.0,physics,10,9300\n\
                   0.0,controller,11,4000\n12.0,controller,12,4100\n20.0,controller,12,4100\n";
        let t = rss_trends(csv, 10.0).unwrap();
        assert_eq!(
            t[0],
            RssTrend {
                name: "physics".into(),
                pid: 10,
                samples: 3,
                after_warmup_kib: 9000,
                final_kib: 9300,
                peak_kib: 9300
            }
        );
        assert!((t[0].growth() - 300.0 / 9000.0).abs() < 1e-12);
        assert_eq!((t[1].pid, t[1].samples, t[1].after_warmup_kib), (12, 2, 4100), "the restarted controller");
        assert!(rss_trends("time_s,name,pid,rss_kib\n1,physics,x,3\n", 0.0)
            .unwrap_err()
            .to_string()
            .contains("line 2"));
    }
}
