//! quadvtc-estimator: Sensors in, Estimate out, every tick. Never reads Truth.

use anyhow::{anyhow, Context, Result};
use clap::Parser;
use quadvtc_ipc::{monotonic_ns, new_waitset, open_node, serve, wait_until, write_stats, Inbox, LastAnswer, Outbox, Seen, ServiceArgs, TelemetryCounters, TelemetryReporter};
use quadvtc_shared::config::Config;
use quadvtc_shared::frozen_sensor::FrozenSensorDetector;
use quadvtc_shared::estimator::{Estimator, SensorReading};
use quadvtc_shared::logs::EstimateRecord;
use quadvtc_shared::messages::{Estimate, Sensors};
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
    let dt = 1.0 / config.control_rate;
    let mut estimator = Estimator::new(config.estimator, config.body_height);
    let log_path = args.run_dir.join("estimate.csv");
    // A restarted estimator carries on the first one's log rather than truncating it.
    let file = std::fs::OpenOptions::new()
        .create(true)
        .read(true)
        .write(true)
        .append(args.restarted)
        .truncate(!args.restarted)
        .open(&log_path)
        .with_context(|| format!("cannot create {}", log_path.display()))?;
    if args.restarted {
        drop_partial_last_line(&file).with_context(|| format!("cannot tidy {}", log_path.display()))?;
    }
    let fresh = file.metadata().map(|m| m.len() == 0).unwrap_or(true);
    let mut log = std::io::BufWriter::new(file);
    if fresh {
        EstimateRecord::write_header(&mut log)?;
    }

    let node = open_node(&args.run_id, "estimator")?;
    let mut estimate_out = Outbox::<Estimate>::open(&node)?;
    let mut telemetry = TelemetryReporter::open(&node, "estimator", 100)?;
    let peer_timeout = Duration::from_secs_f64(args.peer_timeout);
    wait_until(&args.run_id, "the planner to subscribe to Estimate", peer_timeout, || estimate_out.subscribers() >= 1)?;
    let sensors_in = Inbox::<Sensors>::open(&node)?;
    let waitset = new_waitset()?;
    let _guard = waitset.attach_notification(sensors_in.listener()).map_err(|e| anyhow!("waitset: {e:?}"))?;

    let mut faults = args.faults_for("estimator")?;
    let mut samples = Vec::with_capacity(16);
    let mut last_reading: Option<SensorReading> = None;
    let mut last_answer = LastAnswer::<Estimate>::default();
    let mut repeats = 0u64;
    let mut invalid = 0u64;
    let mut frozen = FrozenSensorDetector::new(config.watchdog_ticks, config.sensors.gyro_noise > 0.0);
    let mut frozen_ticks = 0u64;
    let ended = serve(&args.run_id, &waitset, Duration::from_millis(100), peer_timeout, || sensors_in.publishers() > 0, || {
        samples.clear();
        sensors_in.receive_all(&mut samples)?;
        for s in &samples {
            match last_answer.check(s.header.tick) {
                Seen::Repeat(answer) => {
                    repeats += 1;
                    estimate_out.send(answer, s.header.tick, s.header.sim_time)?;
                    continue;
                }
                Seen::Old => continue,
                Seen::New => {}
            }
            // An invalid sample (NaN from a broken sensor) is counted and the last good one reused.
            let reading = match s.to_reading() {
                Ok(r) => r,
                Err(e) => {
                    invalid += 1;
                    if invalid <= 3 {
                        eprintln!("quadvtc-estimator: {e}");
                    }
                    match last_reading {
                        Some(r) => r,
                        None => continue,
                    }
                }
            };
            if last_reading.is_none() && s.header.tick > 0 {
                eprintln!("quadvtc-estimator: joined the run at tick {}: starting from a level attitude", s.header.tick);
                estimator.joining_mid_run();
            }
            last_reading = Some(reading);
            let start = monotonic_ns();
            // A bit-identical IMU repeat (a hung board) carries no news: hold the attitude.
            let state = if frozen.frozen(&s.gyro, &s.accel) {
                frozen_ticks += 1;
                estimator.hold_stale()
            } else {
                estimator.step(&robot, &reading, dt)
            };
            let msg = Estimate { drives_damping_ticks: s.drives_damping_ticks, ..Estimate::from_state(Default::default(), &state) };
            estimate_out.send_unless_dropped(msg, s.header.tick, s.header.sim_time, &mut faults)?;
            last_answer.record(s.header.tick, msg);
            let counters = TelemetryCounters { received: sensors_in.received(), seq_gaps: sensors_in.seq_gaps(), ..Default::default() };
            telemetry.tick(s.header.tick, s.header.sim_time, monotonic_ns() - start, counters)?;
            let [r, p, y] = msg.roll_pitch_yaw;
            let record = EstimateRecord {
                tick: s.header.tick,
                time_s: s.header.sim_time,
                roll_deg: r.to_degrees(),
                pitch_deg: p.to_degrees(),
                yaw_deg: y.to_degrees(),
                velocity_mps: msg.body_velocity,
                height_m: msg.body_height,
            };
            record.write_row(&mut log)?;
        }
        Ok(!samples.is_empty())
    })?;
    log.flush()?;
    write_stats(
        &args.run_dir,
        "estimator.stats.json",
        serde_json::json!({
            "service": "estimator",
            "ended": format!("{ended:?}"),
            "sensors_received": sensors_in.received(),
            "sensors_seq_gaps": sensors_in.seq_gaps(),
            "invalid_samples": invalid,
            "repeated_inputs": repeats,
            "frozen_sensor_ticks": frozen_ticks,
            "faults_applied": faults.applied,
            "mean_compute_us": telemetry.mean_compute_us(),
        }),
    )?;
    Ok(())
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
