//! quadvtc-estimator: Sensors in, Estimate out, every tick, around
//! [`EstimatorNode`](quadvtc_shared::nodes::EstimatorNode) (never reads Truth). This binary is its
//! adapter: iceoryx2 ports, the wait loop, faults, `estimate.csv`, log lines and the stats file.

use anyhow::{anyhow, Context, Result};
use clap::Parser;
use quadvtc_ipc::{new_waitset, open_node, serve, wait_until, write_node_stats, Inbox, Outbox, ServiceArgs, TelemetryCounters, TelemetryReporter};
use quadvtc_shared::config::Config;
use quadvtc_shared::logs::EstimateRecord;
use quadvtc_shared::messages::{Estimate, Sensors};
use quadvtc_shared::nodes::EstimatorNode;
use quadvtc_shared::robot::RobotModel;
use std::io::Write;
use std::time::Duration;

#[derive(Parser)]
#[command(name = "quadvtc-estimator", about = "quadvtc's state estimator process (started by `quadvtc run`)")]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
}

fn main() {
    if let Err(e) = run(Args::parse().service) {
        eprintln!("quadvtc-estimator: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: ServiceArgs) -> Result<()> {
    let config = Config::load(&args.config)?;
    let robot = RobotModel::from_urdf_file(&config.urdf)?;
    let mut estimator = EstimatorNode::new(&config, &robot);
    let mut log = open_log(&args)?;
    let mut faults = args.faults_for("estimator")?;

    let node = open_node(&args.run_id, "estimator")?;
    let mut estimate_out = Outbox::<Estimate>::open(&node)?;
    let mut telemetry = TelemetryReporter::open(&node, "estimator", 100)?;
    let peer_timeout = Duration::from_secs_f64(args.peer_timeout);
    wait_until(&args.run_id, "the planner to subscribe to Estimate", peer_timeout, || estimate_out.subscribers() >= 1)?;
    let sensors_in = Inbox::<Sensors>::open(&node)?;
    let waitset = new_waitset()?;
    let _guard = waitset.attach_notification(sensors_in.listener()).map_err(|e| anyhow!("waitset: {e:?}"))?;

    let mut samples = Vec::with_capacity(16);
    let ended = serve(&args.run_id, &waitset, Duration::from_millis(100), peer_timeout, || sensors_in.publishers() > 0, || {
        samples.clear();
        sensors_in.receive_all(&mut samples)?;
        for s in &samples {
            let answer = estimator.step(s);
            for event in estimator.drain_events() {
                eprintln!("quadvtc-estimator: {event}");
            }
            let Some(a) = answer else { continue };
            if a.repeat {
                estimate_out.send(a.estimate, a.tick, a.sim_time)?;
                continue;
            }
            estimate_out.send_unless_dropped(a.estimate, a.tick, a.sim_time, &mut faults)?;
            let counters = TelemetryCounters { received: sensors_in.received(), seq_gaps: sensors_in.seq_gaps(), ..Default::default() };
            telemetry.tick(a.tick, a.sim_time, a.compute_ns, counters)?;
            a.record().write_row(&mut log)?;
        }
        Ok(!samples.is_empty())
    })?;
    log.flush()?;
    let ports = serde_json::json!({
        "service": "estimator",
        "ended": format!("{ended:?}"),
        "sensors_received": sensors_in.received(),
        "sensors_seq_gaps": sensors_in.seq_gaps(),
        "faults_applied": faults.applied,
        "mean_compute_us": telemetry.mean_compute_us(),
    });
    write_node_stats(&args.run_dir, "estimator.stats.json", ports, estimator.stats())
}

/// `estimate.csv` in the run directory. A restarted estimator carries on the first one's log
/// (cut back to its last whole line: the process it replaces was killed mid-write).
fn open_log(args: &ServiceArgs) -> Result<std::io::BufWriter<std::fs::File>> {
    let path = args.run_dir.join("estimate.csv");
    let file = std::fs::OpenOptions::new()
        .create(true)
        .read(true)
        .write(true)
        .append(args.restarted)
        .truncate(!args.restarted)
        .open(&path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    if args.restarted {
        drop_partial_last_line(&file).with_context(|| format!("cannot tidy {}", path.display()))?;
    }
    let fresh = file.metadata().map(|m| m.len() == 0).unwrap_or(true);
    let mut log = std::io::BufWriter::new(file);
    if fresh {
        EstimateRecord::write_header(&mut log)?;
    }
    Ok(log)
}
/// The process this one replaces was killed mid-write: cut its log back to its last whole line.
fn drop_partial_last_line(file: &std::fs::File) -> std::io::Result<()> {
    use std::io::{Read, Seek, SeekFrom};
    let len = file.metadata()?.len();
    let from = len.saturating_sub(4096);
    let mut tail = Vec::new();
    let mut reader = file;
    reader.seek(SeekFrom::Start(from))?;
    reader.read_to_end(&mut tail)?;
    let keep = match tail.iter().rposition(|&b| b == b'\n') {
        Some(i) => from + i as u64 + 1,
        None => from,
    };
    if keep < len {
        file.set_len(keep)?;
    }
    Ok(())
}
