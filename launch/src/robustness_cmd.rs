//! `quadvtc robustness`: the survival map of the control laws (the campaign's plain part is
//! `quadvtc_shared::run::robustness`). Each trial is one run of the in-process stack (the same
//! nodes as the processes, in lockstep), ended early once the robot has fallen; the trials run on
//! `--jobs` threads, each bisection on one thread, so the result does not depend on `--jobs`.

use crate::launch_file::resolve_config;
use crate::plot::{line_figure, Series};
use crate::request::RunRequest;
use anyhow::{bail, Context, Result};
use plotters::style::RGBColor;
use quadvtc_physics::in_process::InProcessStack;
use quadvtc_physics::sim::WorldSettings;
use quadvtc_physics::truth_log::truth_record;
use quadvtc_shared::config::Config;
use quadvtc_shared::control::planner::PostureReference;
use quadvtc_shared::data::logs::TruthRecord;
use quadvtc_shared::robot::{LegId, RobotModel};
use quadvtc_shared::run::ground_figures::ground_figures;
use quadvtc_shared::run::metrics::FallCriteria;
use quadvtc_shared::run::options::ControllerKind;
use quadvtc_shared::run::robustness::{
    self, apply, bounds, next_magnitude, push_time, Axis, Baseline, Bisection, Campaign, Scales, Task, Trial,
    TrialOutcome, BAND_MARGIN_DEG,
};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// `quadvtc robustness`'s arguments (its help is the command's, in `cli.rs`).
#[derive(clap::Args, Debug)]
pub struct RobustnessArgs {
    /// The control laws, comma-separated
    #[arg(long, default_value = "vtc,olc", value_delimiter = ',', value_parser = quadvtc_ipc::args::law_parser())]
    pub controller: Vec<quadvtc_ipc::ControllerKind>,
    /// The axes, comma-separated [default: all]: push_lateral, push_forward, push_backward,
    /// slope_up, slope_down, step_up, step_down, rough, payload_centre, payload_offset,
    /// low_friction, slippery_slope_up, slippery_slope_down, mass_scale
    #[arg(long, value_delimiter = ',', value_parser = parse_axis)]
    pub axes: Vec<Axis>,
    /// Bisection steps after the top of each range
    #[arg(long, default_value_t = 4)]
    pub steps: usize,
    /// Threads [default: all cores]
    #[arg(long, value_parser = parse_jobs)]
    pub jobs: Option<usize>,
    /// Run every N-th bisection from the I-th (0 ≤ I < N)
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    pub shard: Option<(usize, usize)>,
    /// Simulated seconds per trial [default: the config's gait.duration_s]
    #[arg(long)]
    pub duration: Option<f64>,
    /// An earlier campaign's robustness.json: each figure against it
    #[arg(long, value_name = "FILE")]
    pub against: Option<PathBuf>,
    /// Output directory
    #[arg(long, default_value = "runs/robustness", value_name = "DIR")]
    pub out: PathBuf,
    /// Launch file whose config is used [default: launch/trot.toml]
    #[arg(long, value_name = "PATH")]
    pub launch: Option<PathBuf>,
    /// Instead of the map: each axis once at the foot placement targets (docs/robustness.md),
    /// pushes at the first phase; writes targets.json and targets.md
    #[arg(long)]
    pub targets: bool,
    /// With --targets: each push at every one of the 8 gait phases, as the targets ask (8 runs
    /// a push axis instead of 1)
    #[arg(long, requires = "targets")]
    pub all_phases: bool,
    /// The whole map once per sensor noise seed, comma-separated (e.g. 1,2,3,4,5), each into
    /// DIR/seed-S/, and DIR/seeds.md: each cell at each seed, its median and spread, and at how
    /// many seeds the first law survives at least as much as the second. A cell that moves with
    /// the seed is on an edge of the map
    #[arg(
        long,
        value_delimiter = ',',
        value_parser = clap::value_parser!(u64).range(..=i64::MAX as u64),
        conflicts_with_all = ["targets", "shard", "against"]
    )]
    pub seeds: Vec<u64>,
}

#[derive(clap::Subcommand, Debug)]
pub enum RobustnessAction {
    /// Join the shards of one campaign (each DIR holds a robustness.json) into one
    Merge {
        /// The shards' output directories
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output directory
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
}

/// `--jobs`: a thread count of at least 1.
pub(crate) fn parse_jobs(text: &str) -> Result<usize, String> {
    match text.parse::<usize>() {
        Ok(0) => Err("0 threads would run nothing; give at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("{e}")),
    }
}

pub(crate) fn parse_axis(text: &str) -> Result<Axis, String> {
    Axis::parse(text)
}

/// What to run.
#[derive(Clone)]
pub struct RobustnessPlan {
    pub controllers: Vec<ControllerKind>,
    pub axes: Vec<Axis>,
    pub steps: usize,
    pub jobs: usize,
    /// (I, N): every N-th task from the I-th.
    pub shard: (usize, usize),
    pub duration: Option<f64>,
    pub against: Option<PathBuf>,
    pub out: PathBuf,
}

/// `quadvtc robustness [merge]`, for the robot `request` names (`--targets` is `targets_cmd`'s).
pub fn main(action: Option<RobustnessAction>, args: RobustnessArgs, request: &RunRequest) -> Result<()> {
    if let Some(RobustnessAction::Merge { dirs, out }) = action {
        return merge(&dirs, &out);
    }
    let seeds = args.seeds.clone();
    let repeated = seeds.iter().enumerate().find_map(|(k, s)| seeds[..k].iter().position(|t| t == s).map(|j| (j, k)));
    if let Some((first, again)) = repeated {
        let seed = seeds[again];
        bail!(
            "robustness --seeds: seed {seed} is given twice (at places {} and {}); each seed's campaign \
             is written to DIR/seed-{seed}/",
            first + 1,
            again + 1
        );
    }
    let plan = plan(args);
    if seeds.is_empty() {
        return robustness(request, &plan);
    }
    at_seeds(request, &plan, &seeds)
}

/// The campaign of `plan` once per sensor seed, into `plan.out`/seed-S/, and the cells side by
/// side in `plan.out`/seeds.md.
fn at_seeds(request: &RunRequest, plan: &RobustnessPlan, seeds: &[u64]) -> Result<()> {
    let mut campaigns = Vec::new();
    for &seed in seeds {
        let out = plan.out.join(format!("seed-{seed}"));
        let seeded = RunRequest { sensor_seed: Some(seed), ..request.clone() };
        robustness(&seeded, &RobustnessPlan { out: out.clone(), against: None, ..plan.clone() })?;
        campaigns.push(read_campaign(&out.join("robustness.json"))?);
    }
    let md = robustness::seeds_markdown(seeds, &campaigns);
    std::fs::write(plan.out.join("seeds.md"), &md)
        .with_context(|| format!("writing {}", plan.out.join("seeds.md").display()))?;
    print!("{md}");
    println!("quadvtc robustness: {} seeds; wrote {}", seeds.len(), plan.out.join("seeds.md").display());
    Ok(())
}

/// What `args` asks to run.
pub fn plan(args: RobustnessArgs) -> RobustnessPlan {
    let RobustnessArgs {
        controller,
        axes,
        steps,
        jobs,
        shard,
        duration,
        against,
        out,
        launch: _,
        targets: _,
        all_phases: _,
        seeds: _,
    } = args;
    RobustnessPlan {
        controllers: controller,
        axes: if axes.is_empty() { Axis::ALL.to_vec() } else { axes },
        steps,
        jobs: jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        shard: shard.unwrap_or((0, 1)),
        duration,
        against,
        out,
    }
}

/// `mode`'s undisturbed run: its figures, and its roll and pitch band, against which pushes are
/// judged.
pub(crate) fn baseline(robot: &RobotModel, config: &Config, mode: ControllerKind) -> Baseline {
    let trace = run_trial(robot, config, mode);
    let o = outcome(&trace, config, robot, None, None);
    let (roll, pitch) = band(&trace, config.startup);
    Baseline { verdict: o.judge(None), outcome: o, roll_band_deg: roll, pitch_band_deg: pitch }
}

/// `--shard I/N`.
pub fn parse_shard(text: &str) -> Result<(usize, usize), String> {
    let bad = || format!("'{text}' is not a shard I/N with 0 ≤ I < N (e.g. 0/4)");
    let (i, n) = text.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (i.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// One trial's run: the world `config` describes, `mode`'s law, ended once fallen.
pub(crate) struct RunTrace {
    pub rows: Vec<TruthRecord>,
    /// The estimator's answer each tick, beside `rows`.
    pub estimates: Vec<quadvtc_shared::data::logs::EstimateRecord>,
    pub refused: Option<String>,
    pub diverged_at_s: Option<f64>,
    /// The drives' share of joint-steps at the effort limit, by role.
    pub saturation: [f64; 3],
}

pub(crate) fn fall_criteria(config: &Config, robot: &RobotModel) -> FallCriteria {
    let foot_radius = robot.legs.iter().map(|l| l.foot_radius).fold(0.0, f64::max);
    FallCriteria { min_height: 0.5 * (config.body_height + foot_radius), max_tilt_deg: 30.0 }
}

/// One run of the in-process stack for `config.duration`, ended early once the robot has fallen
/// or the simulation diverged.
pub(crate) fn run_trial(robot: &RobotModel, config: &Config, mode: ControllerKind) -> RunTrace {
    let mut stack = match InProcessStack::with_world(robot, config, mode, WorldSettings::of(config)) {
        Ok(s) => s,
        Err(e) => {
            return RunTrace {
                rows: Vec::new(),
                estimates: Vec::new(),
                refused: Some(e.to_string()),
                diverged_at_s: None,
                saturation: [0.0; 3],
            }
        }
    };
    let fall = fall_criteria(config, robot);
    let terrain = &config.world.terrain;
    let ticks = (config.duration / config.dt()).round() as usize;
    let mut rows = Vec::with_capacity(ticks);
    let mut estimates = Vec::with_capacity(ticks);
    for _ in 0..ticks {
        match stack.step() {
            Ok(t) => {
                let r = truth_record(t.tick, &t.truth);
                estimates.push(t.estimate.record());
                let [x, y, z] = r.position_m;
                let fallen = z - terrain.height(x, y) < fall.min_height
                    || r.roll_deg.abs().max(r.pitch_deg.abs()) > fall.max_tilt_deg;
                rows.push(r);
                if let Some(at) = stack.engine_health().diverged_at_s {
                    let saturation = stack.drives.stats().saturation_share();
                    return RunTrace { rows, estimates, refused: None, diverged_at_s: Some(at), saturation };
                }
                if fallen {
                    break;
                }
            }
            Err(e) => {
                let saturation = stack.drives.stats().saturation_share();
                return RunTrace { rows, estimates, refused: Some(e.to_string()), diverged_at_s: None, saturation };
            }
        }
    }
    let saturation = stack.drives.stats().saturation_share();
    RunTrace { rows, estimates, refused: None, diverged_at_s: None, saturation }
}

/// The outcome of `trace` on `axis` (`None`: undisturbed), the band (roll, pitch, deg) being the
/// undisturbed run's.
pub(crate) fn outcome(
    trace: &RunTrace,
    config: &Config,
    robot: &RobotModel,
    axis: Option<Axis>,
    band: Option<([f64; 2], [f64; 2])>,
) -> TrialOutcome {
    let radii = LegId::ALL.map(|id| robot.leg(id).foot_radius);
    let g = ground_figures(&trace.rows, &config.world.terrain, radii, config.startup, fall_criteria(config, robot));
    let walk = config.duration - config.startup;
    let start_x = trace.rows.iter().find(|r| r.time_s >= config.startup).map(|r| r.position_m[0]);
    let travel = match (start_x, trace.rows.last()) {
        (Some(x0), Some(last)) if g.fell_at_s.is_none() => last.position_m[0] - x0,
        _ => 0.0,
    };
    let last_outside_band_s = band.and_then(|(roll, pitch)| {
        let m = BAND_MARGIN_DEG;
        trace
            .rows
            .iter()
            .rev()
            .filter(|r| r.time_s >= config.startup)
            .filter(|r| {
                r.roll_deg < roll[0] - m
                    || r.roll_deg > roll[1] + m
                    || r.pitch_deg < pitch[0] - m
                    || r.pitch_deg > pitch[1] + m
            })
            .map(|r| r.time_s)
            .next()
    });
    let off_reference_max_deg = axis.filter(|a| a.is_slope()).map(|_| match config.posture.reference {
        PostureReference::Terrain => g.roll_to_terrain_max_deg.max(g.pitch_to_terrain_max_deg),
        PostureReference::Level => (trace.rows.iter().filter(|r| r.time_s >= config.startup))
            .map(|r| r.roll_deg.abs().max(r.pitch_deg.abs()))
            .fold(0.0, f64::max),
    });
    TrialOutcome {
        fell_at_s: g.fell_at_s,
        travel_share: travel / (config.gait.ideal_speed() * walk),
        last_outside_band_s,
        off_reference_max_deg,
        refused: trace.refused.clone(),
        diverged_at_s: trace.diverged_at_s,
    }
}

/// The walk's roll and pitch bands ([min, max], deg).
pub(crate) fn band(trace: &RunTrace, startup: f64) -> ([f64; 2], [f64; 2]) {
    let walking = trace.rows.iter().filter(|r| r.time_s >= startup);
    let fold = |f: fn(&TruthRecord) -> f64| {
        walking.clone().map(f).fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], v| [lo.min(v), hi.max(v)])
    };
    (fold(|r| r.roll_deg), fold(|r| r.pitch_deg))
}

/// The robot's scales for the table.
pub(crate) fn scales(config: &Config, robot: &RobotModel) -> Scales {
    let foot_x: Vec<f64> = robot.legs.iter().map(|l| l.frame.origin.x).collect();
    let (lo, hi) = foot_x.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    Scales {
        stance_height_m: config.body_height,
        step_height_m: config.gait.step_height,
        mass_kg: robot.total_mass,
        front_hip_x_m: hi,
        feet_span_x_m: hi - lo,
    }
}

/// A progress line on stderr: a bar on a terminal, a line every tenth elsewhere.
pub(crate) struct Progress {
    /// The command, first on the line.
    pub label: &'static str,
    pub done: AtomicUsize,
    pub expected: usize,
    pub bar: bool,
}

impl Progress {
    pub fn new(label: &'static str, expected: usize) -> Progress {
        Progress { label, done: AtomicUsize::new(0), expected, bar: std::io::stderr().is_terminal() }
    }

    pub fn tick(&self) {
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        let expected = self.expected.max(done);
        if self.bar {
            let filled = 30 * done / expected;
            eprint!("\r{}: [{}{}] {done}/≤{expected} trials", self.label, "#".repeat(filled), "-".repeat(30 - filled));
        } else if done.is_multiple_of((expected / 10).max(1)) {
            eprintln!("{}: {done} of at most {expected} trials", self.label);
        }
    }
}

pub fn robustness(request: &RunRequest, plan: &RobustnessPlan) -> Result<()> {
    // Read before the trials: a bad file found after minutes of them would leave no table.
    let earlier = plan.against.as_deref().map(read_campaign).transpose()?;
    let mut config = resolve_config(request)?;
    if let Some(d) = plan.duration {
        if !(d > config.startup && d <= quadvtc_shared::config::MAX_DURATION_S) {
            bail!("--duration {d}: must be longer than the start-up stand ({} s)", config.startup);
        }
        config.duration = d;
    }
    let last_push = push_time(&config, robustness::PUSH_PHASES - 1) + robustness::RECOVERY_S;
    if plan.axes.iter().any(|a| a.is_push()) && last_push > config.duration {
        bail!(
            "the runs last {} s, and the last push needs {last_push:.2} s (start-up, three gait periods and {} s to recover): raise --duration",
            config.duration,
            robustness::RECOVERY_S
        );
    }
    let robot = config.load_robot()?;
    let scales = scales(&config, &robot);
    let names: Vec<String> = plan.controllers.iter().map(|c| c.to_string()).collect();
    let tasks = robustness::tasks(&plan.axes, plan.controllers.len(), plan.shard);
    std::fs::create_dir_all(&plan.out).with_context(|| format!("creating {}", plan.out.display()))?;
    let progress = Progress::new("robustness", plan.controllers.len() + tasks.len() * (plan.steps + 1));
    let started = std::time::Instant::now();

    // The undisturbed runs first: each law's band, against which pushes are judged.
    let baselines: Vec<(String, Baseline)> = parallel(plan.jobs, &plan.controllers, |&mode| {
        let b = baseline(&robot, &config, mode);
        progress.tick();
        (mode.to_string(), b)
    });
    let bands: Vec<([f64; 2], [f64; 2])> = baselines.iter().map(|(_, b)| (b.roll_band_deg, b.pitch_band_deg)).collect();

    let bisections: Vec<Bisection> = parallel(plan.jobs, &tasks, |task: &Task| {
        let Task { axis, controller, phase } = *task;
        let mode = plan.controllers[controller];
        let range = scales.range(axis);
        let mut trials: Vec<Trial> = Vec::new();
        while let Some(m) = next_magnitude(range, &trials, plan.steps) {
            let trial_config = apply(&config, &scales, axis, m, phase);
            let trace = run_trial(&robot, &trial_config, mode);
            progress.tick();
            let band = axis.is_push().then_some(bands[controller]);
            let o = outcome(&trace, &trial_config, &robot, Some(axis), band);
            let verdict = o.judge(axis.is_push().then(|| push_time(&config, phase)));
            trials.push(Trial { magnitude: m, verdict, outcome: o });
        }
        let (survived, failed) = bounds(range, &trials);
        let failed_by = failed.and_then(|f| trials.iter().find(|t| t.magnitude == f).map(|t| t.verdict));
        Bisection { axis, controller: mode.to_string(), phase, survived, failed, failed_by, trials }
    });
    if progress.bar {
        eprintln!();
    }
    let mut campaign = Campaign {
        robot: format!("{} ({})", robot.name, robot.source.file_name().map_or("?".into(), |f| f.to_string_lossy())),
        config_crc32: crc32fast::hash(config.text.as_bytes()),
        controllers: names,
        axes: plan.axes.clone(),
        steps: plan.steps,
        duration_s: config.duration,
        scales,
        shard: [plan.shard.0, plan.shard.1],
        baselines: baselines.into_iter().collect(),
        bisections,
    };
    campaign.sort();
    write_campaign(&campaign, &plan.out, earlier.as_ref())?;
    if plan.shard.1 == 1 {
        plot_campaign(&campaign, &config, &robot, plan)?;
    }
    println!(
        "quadvtc robustness: {} trials in {:.0} s on {} jobs; wrote {}",
        progress.done.load(Ordering::Relaxed),
        started.elapsed().as_secs_f64(),
        plan.jobs,
        plan.out.join("robustness.json").display()
    );
    Ok(())
}

/// `f` over `items` on `jobs` threads, the results in the items' order.
pub(crate) fn parallel<T: Sync, R: Send>(jobs: usize, items: &[T], f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1).min(items.len().max(1)) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(item) = items.get(k) else { break };
                let r = f(item);
                results.lock().expect("a trial thread panicked")[k] = Some(r);
            });
        }
    });
    results.into_inner().expect("a trial thread panicked").into_iter().map(|r| r.expect("every item ran")).collect()
}

fn write_campaign(campaign: &Campaign, out: &Path, earlier: Option<&Campaign>) -> Result<()> {
    let json = serde_json::to_string_pretty(campaign)?;
    std::fs::write(out.join("robustness.json"), json + "\n")?;
    let mut md = robustness::markdown(campaign);
    if let Some(earlier) = earlier {
        md.push_str(&against_table(campaign, earlier));
    }
    std::fs::write(out.join("robustness.md"), &md)?;
    print!("{md}");
    Ok(())
}

fn read_campaign(path: &Path) -> Result<Campaign> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a robustness.json", path.display()))
}

/// The worst-phase survived magnitudes of `now` against `earlier`'s (the same axes and laws).
fn against_table(now: &Campaign, earlier: &Campaign) -> String {
    let mut out = format!(
        "\n## Against {}\n\n| axis | controller | earlier | now | moved |\n|---|---|---|---|---|\n",
        earlier.robot
    );
    for &axis in &now.axes {
        for name in &now.controllers {
            let (Some(a), Some(b)) = (earlier.worst(axis, name), now.worst(axis, name)) else { continue };
            // One bisection step of the range is the resolution of either figure.
            let resolution = now.scales.range(axis) / 2f64.powi(now.steps as i32);
            let moved = if (b.survived - a.survived).abs() > resolution { "yes" } else { "" };
            out.push_str(&format!("| {} | {name} | {:.3} | {:.3} | {moved} |\n", axis.name(), a.survived, b.survived));
        }
    }
    out
}

/// `quadvtc robustness merge DIR...`: the shards' campaigns joined into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<()> {
    let shards = dirs.iter().map(|d| read_campaign(&d.join("robustness.json"))).collect::<Result<Vec<_>>>()?;
    let mut merged = Campaign::merge(shards).map_err(|e| anyhow::anyhow!("{e}"))?;
    merged.sort();
    std::fs::create_dir_all(out)?;
    write_campaign(&merged, out, None)?;
    println!("quadvtc robustness merge: {} shards; wrote {}", dirs.len(), out.join("robustness.json").display());
    Ok(())
}

const COLORS: [RGBColor; 4] =
    [RGBColor(31, 119, 180), RGBColor(230, 110, 20), RGBColor(44, 160, 44), RGBColor(214, 39, 40)];

/// `survived.png` (each axis's dimensionless survived magnitude per law) and, with a push axis,
/// `push_attitude.png` (roll and pitch around the largest survived lateral push, per law).
fn plot_campaign(c: &Campaign, config: &Config, robot: &RobotModel, plan: &RobustnessPlan) -> Result<()> {
    let series: Vec<Series> = c
        .controllers
        .iter()
        .enumerate()
        .map(|(k, name)| Series {
            name: name.as_str(),
            color: COLORS[k % COLORS.len()],
            dashed: false,
            points: c
                .axes
                .iter()
                .enumerate()
                .filter_map(|(i, &a)| c.worst(a, name).map(|b| (i as f64, c.scales.dimensionless(a, b.survived))))
                .collect(),
        })
        .collect();
    let caption = "largest survived magnitude, dimensionless, by axis (numbered as in robustness.md)";
    line_figure(
        &plan.out.join("survived.png"),
        &format!("Robustness: {}", c.robot),
        &[(caption, "axis #", "largest survived", series)],
        (1400, 700),
    )?;
    let Some(&axis) = c.axes.iter().find(|a| a.is_push()) else { return Ok(()) };
    let scales = c.scales;
    let mut traces = Vec::new();
    for (k, mode) in plan.controllers.iter().enumerate() {
        let Some(b) = c.worst(axis, &c.controllers[k]) else { continue };
        let trace = run_trial(robot, &apply(config, &scales, axis, b.survived, b.phase), *mode);
        let at = push_time(config, b.phase);
        traces.push((c.controllers[k].clone(), b.survived, trace, at));
    }
    let attitude = |pick: fn(&TruthRecord) -> f64| -> Vec<Series> {
        traces
            .iter()
            .enumerate()
            .map(|(k, (_, _, trace, at))| Series {
                name: c.controllers[k].as_str(),
                color: COLORS[k % COLORS.len()],
                dashed: false,
                points: trace.rows.iter().filter(|r| r.time_s >= at - 0.5).map(|r| (r.time_s - at, pick(r))).collect(),
            })
            .collect()
    };
    let title: Vec<String> = traces.iter().map(|(n, m, _, _)| format!("{n} at {m:.3} m/s")).collect();
    line_figure(
        &plan.out.join("push_attitude.png"),
        &format!("{} pushes: the largest survived, worst phase ({})", axis.name(), title.join(", ")),
        &[
            ("roll", "time since the push, s", "deg", attitude(|r| r.roll_deg)),
            ("pitch", "time since the push, s", "deg", attitude(|r| r.pitch_deg)),
        ],
        (1200, 800),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use quadvtc_shared::run::robustness::Verdict;

    #[test]
    fn a_shard_is_i_of_n_and_a_bad_one_is_named() {
        assert_eq!(parse_shard("1/4"), Ok((1, 4)));
        for bad in ["4/4", "x/2", "1", "0/0"] {
            assert!(parse_shard(bad).unwrap_err().contains(bad), "{bad}");
        }
    }

    #[test]
    fn a_verdict_is_what_the_trial_did() {
        assert_eq!(TrialOutcome { travel_share: 1.0, ..Default::default() }.judge(None), Verdict::Survived);
    }
}
