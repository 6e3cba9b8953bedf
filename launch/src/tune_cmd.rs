//! `quadvtc tune`: the derivation's robot-dependent settings searched for the widest margin on
//! the bounds of docs/robots.md and the most robustness targets met (the search is
//! `quadvtc_shared::run::tune`). Each candidate is a VTC trot of the in-process stack on flat
//! ground per sensor seed, then each robustness axis once at its target; the runs of a step go on
//! `--jobs` threads, and what is kept depends only on their figures, so the result does not
//! depend on `--jobs`.

use crate::robustness_cmd::{band, fall_criteria, parallel, parse_axis, run_trial, scales, Progress, RunTrace};
use crate::targets_cmd::target_trial;
use anyhow::{Context, Result};
use quadvtc_shared::config::{Config, Engine};
use quadvtc_shared::robot::{LegId, RobotModel};
use quadvtc_shared::run::derived::DerivedConfig;
use quadvtc_shared::run::metrics::{run_figures, swing_lifts, EstimateRow, TruthRow};
use quadvtc_shared::run::options::ControllerKind;
use quadvtc_shared::run::robustness::{self, Axis};
use quadvtc_shared::run::rules::Rules;
use quadvtc_shared::run::tune::{self, Figures, Search, Setting, TargetVerdict};
use std::path::{Path, PathBuf};

/// `quadvtc tune`'s and `quadvtc init --tune`'s search options.
#[derive(clap::Args, Debug, Clone)]
pub struct TuneArgs {
    /// Threads [default: all cores]
    #[arg(long, value_parser = crate::robustness_cmd::parse_jobs)]
    pub jobs: Option<usize>,
    /// Passes over the six settings (a pass that changes nothing ends the search)
    #[arg(long, default_value_t = 2)]
    pub passes: usize,
    /// Simulated seconds per candidate trot and per robustness trial
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// The robustness axes that count, each run once at its target (docs/robustness.md)
    /// [default: every axis with a target]
    #[arg(long, value_delimiter = ',', value_parser = parse_axis, conflicts_with = "flat")]
    pub axes: Vec<Axis>,
    /// Score the flat trot alone: no robustness trials
    #[arg(long)]
    pub flat: bool,
    /// Sensor seeds per candidate's flat trot (from the config's sensors.seed on); a candidate
    /// scores its worst
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u64).range(1..=16))]
    pub seeds: u64,
}

impl TuneArgs {
    /// The axes that count, with their targets.
    fn axes(&self) -> Vec<(Axis, f64)> {
        if self.flat {
            return Vec::new();
        }
        let chosen = if self.axes.is_empty() { Axis::ALL.to_vec() } else { self.axes.clone() };
        chosen.into_iter().filter_map(|a| robustness::target(a).map(|t| (a, t))).collect()
    }
}

/// The robot to tune and how to run it.
pub struct TuneTarget<'a> {
    pub urdf: &'a Path,
    pub package_paths: &'a [PathBuf],
    pub engine: Option<Engine>,
}

/// What `tune` found: the search, and the config file it writes.
pub struct Tuned {
    pub search: Search,
    pub config_text: String,
}

/// The derived configuration `rules` give, with the command line's package paths and engine.
fn derived(robot: &RobotModel, target: &TuneTarget<'_>, rules: &Rules) -> Result<DerivedConfig> {
    let urdf = std::path::absolute(target.urdf).unwrap_or_else(|_| target.urdf.to_path_buf());
    let mut d = DerivedConfig::for_robot_with(robot, &urdf, rules)?.with_package_paths(target.package_paths);
    if let Some(engine) = target.engine {
        d = d.with_engine(engine);
    }
    Ok(d)
}

/// One candidate's configuration, or why it has none.
fn candidate(robot: &RobotModel, target: &TuneTarget<'_>, rules: &Rules, duration: f64) -> Result<Config, String> {
    let d = derived(robot, target, rules).map_err(|e| format!("{e:#}"))?;
    let mut config = d.load(Path::new("(tune candidate)")).map_err(|e| format!("{e:#}"))?;
    config.duration = duration;
    Ok(config)
}

/// The flat trot's figures.
fn flat_figures(robot: &RobotModel, config: &Config, trace: &RunTrace) -> Figures {
    if let Some(why) = &trace.refused {
        return Figures { refused: Some(why.clone()), ..Figures::default() };
    }
    let truth: Vec<TruthRow> = trace.rows.iter().map(TruthRow::from).collect();
    let estimate: Vec<EstimateRow> = trace.estimates.iter().map(EstimateRow::from).collect();
    let fall = fall_criteria(config, robot);
    let f = run_figures(&truth, &estimate, config.startup, config.gait.ideal_speed(), fall);
    let ticks = (config.duration / config.dt()).round() as usize;
    let times: Vec<f64> = trace.rows.iter().map(|r| r.time_s).collect();
    let heights: Vec<[f64; 4]> = trace.rows.iter().map(|r| r.feet_m.map(|p| p[2])).collect();
    let lifts = swing_lifts(&times, &heights, &config.gait_schedule(), config.startup);
    let min_lift = LegId::ALL
        .iter()
        .flat_map(|&l| lifts[l as usize].iter())
        .map(|l| l / config.gait.step_height)
        .fold(f64::INFINITY, f64::min);
    Figures {
        refused: None,
        fell: f.fell || trace.rows.len() < ticks,
        diverged: trace.diverged_at_s.is_some(),
        travel_share: if f.ideal_travel_m > 0.0 { f.travel_m / f.ideal_travel_m } else { 0.0 },
        pitch_max_abs_deg: f.pitch_max_abs_deg,
        roll_max_abs_deg: f.roll_max_abs_deg,
        estimator_rmse_deg: f.estimator_attitude_rmse_deg,
        min_swing_lift_share: if min_lift.is_finite() { min_lift } else { 0.0 },
        saturation_share: trace.saturation,
        targets: Vec::new(),
    }
}

/// A batch of candidates' figures: first every candidate's flat trots (one per seed), then,
/// for those that walked, each axis at its target, judged against the first trot's band. Every
/// run is its own job on `jobs` threads; each candidate's figures depend on its runs alone.
fn evaluate(
    robot: &RobotModel,
    target: &TuneTarget<'_>,
    batch: &[Rules],
    args: &TuneArgs,
    jobs: usize,
    progress: &Progress,
) -> Vec<Figures> {
    let axes = args.axes();
    let configs: Vec<Result<Config, String>> =
        batch.iter().map(|r| candidate(robot, target, r, args.duration)).collect();
    let flat_runs: Vec<(usize, u64)> = (0..batch.len()).flat_map(|c| (0..args.seeds).map(move |s| (c, s))).collect();
    let flat = parallel(jobs, &flat_runs, |&(c, seed)| {
        let result = configs[c].as_ref().map(|config| {
            let mut config = config.clone();
            config.sensors.seed = config.sensors.seed.wrapping_add(seed);
            let trace = run_trial(robot, &config, ControllerKind::VTC);
            (flat_figures(robot, &config, &trace), band(&trace, config.startup))
        });
        progress.tick();
        result
    });
    let mut figures: Vec<Figures> = Vec::with_capacity(batch.len());
    let mut bands = Vec::with_capacity(batch.len());
    for (c, config) in configs.iter().enumerate() {
        let runs = &flat[c * args.seeds as usize..(c + 1) * args.seeds as usize];
        match config {
            Err(why) => {
                figures.push(Figures { refused: Some(why.clone()), ..Figures::default() });
                bands.push(None);
            }
            Ok(_) => {
                let all: Vec<Figures> = runs.iter().filter_map(|r| r.as_ref().ok().map(|r| r.0.clone())).collect();
                let f = Figures::worst_of(&all);
                let walked = f.margin().0 > -1.0;
                bands.push(walked.then(|| runs[0].as_ref().map(|r| r.1).ok()).flatten());
                figures.push(f);
            }
        }
    }
    let trials: Vec<(usize, Axis, f64)> = (0..batch.len())
        .flat_map(|c| axes.iter().map(move |&(a, t)| (c, a, t)))
        .filter(|&(c, _, _)| {
            let run = bands[c].is_some();
            if !run {
                progress.tick();
            }
            run
        })
        .collect();
    let verdicts = parallel(jobs, &trials, |&(c, axis, t)| {
        let config = configs[c].as_ref().expect("only candidates that walked");
        let band = bands[c].expect("only candidates that walked");
        let trial = target_trial(robot, config, &scales(config, robot), ControllerKind::VTC, axis, t, 0, band);
        progress.tick();
        (c, TargetVerdict { axis, verdict: trial.verdict })
    });
    for (c, v) in verdicts {
        figures[c].targets.push(v);
    }
    figures
}

/// What the search says of the robustness targets, in one line.
fn targets_line(search: &Search) -> String {
    if search.targets_run == 0 {
        return "Robustness targets: none run (--flat, or no axis with a target).".into();
    }
    format!(
        "Robustness targets (docs/robustness.md, each once at its target, pushes at the first phase): {} of {} met (derived: {}).",
        search.best_targets_met, search.targets_run, search.start_targets_met
    )
}

/// Search `target`'s settings; the config file of the best, commented with what was found.
pub fn tune(target: &TuneTarget<'_>, args: &TuneArgs) -> Result<Tuned> {
    anyhow::ensure!(args.duration > 0.0 && args.duration.is_finite(), "--duration {}: must be > 0 s", args.duration);
    let robot = RobotModel::from_urdf_file_with_packages(target.urdf, target.package_paths)?;
    for warning in &robot.warnings {
        eprintln!("warning: {warning}");
    }
    // The derivation itself must fit, as for `quadvtc init`: a robot no trot fits is an error.
    derived(&robot, target, &Rules::default())?;
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let runs_per_candidate = args.seeds as usize + args.axes().len();
    let progress = Progress::new("tune", tune::candidates(args.passes) * runs_per_candidate);
    let search =
        tune::search(Rules::default(), args.passes, |batch| evaluate(&robot, target, batch, args, jobs, &progress));
    if progress.bar {
        eprintln!();
    }
    let best = derived(&robot, target, &search.best)?;
    let changed: Vec<String> = Setting::ALL
        .iter()
        .filter(|s| s.get(&search.best) != s.get(&Rules::default()))
        .map(|s| format!("{} {:.3} (derived {:.3})", s.name(), s.get(&search.best), s.get(&Rules::default())))
        .collect();
    let header = format!(
        "# quadvtc configuration for {}, written by `quadvtc tune` ({} candidates, {} s VTC trots, {} sensor seed(s)).\n# Its margin on the bounds of docs/robots.md: {:+.3} (the derived configuration's {:+.3}; 0 is at a bound).\n# {}\n# Changed from the derivation: {}.\n# Values marked \"from the URDF\" were derived from the robot with those settings; edit any of them.\n\n",
        target.urdf.display(),
        search.tried.len(),
        args.duration,
        args.seeds,
        search.best_margin,
        search.start_margin,
        targets_line(&search),
        if changed.is_empty() { "nothing".to_string() } else { changed.join(", ") }
    );
    let config_text = header + &best.text() + &crate::robot_cmd::continuous_joint_ranges(&robot);
    Ok(Tuned { search, config_text })
}

/// `quadvtc tune --out DIR`: DIR/tune.toml (the config), tune.md (the table), tune.json.
pub fn main(target: &TuneTarget<'_>, args: &TuneArgs, out: &Path) -> Result<()> {
    let started = std::time::Instant::now();
    let tuned = tune(target, args)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let config = out.join("tune.toml");
    std::fs::write(&config, &tuned.config_text).with_context(|| format!("cannot write {}", config.display()))?;
    let md = format!(
        "# quadvtc tune: {}\n\nMargin {:+.3} (derived {:+.3}). {}\n{} candidates in {:.0} s. The config: tune.toml. Each figure is the worst of {} sensor seed(s) (`quadvtc run --config tune.toml` runs the first).\n\n{}",
        target.urdf.display(),
        tuned.search.best_margin,
        tuned.search.start_margin,
        targets_line(&tuned.search),
        tuned.search.tried.len(),
        started.elapsed().as_secs_f64(),
        args.seeds,
        tune::markdown(&tuned.search)
    );
    std::fs::write(out.join("tune.md"), &md)?;
    std::fs::write(out.join("tune.json"), serde_json::to_string_pretty(&tuned.search)? + "\n")?;
    print!("{md}");
    eprintln!("quadvtc tune: wrote {} (run it: quadvtc run --config {})", config.display(), config.display());
    Ok(())
}

/// `quadvtc init --tune`: the config `quadvtc tune` finds, written to `out`.
pub fn init(urdf: &Path, out: &Path, package_paths: &[PathBuf], args: &TuneArgs) -> Result<()> {
    crate::robot_cmd::refuse_existing(out)?;
    let target = TuneTarget { urdf, package_paths, engine: None };
    let tuned = tune(&target, args)?;
    // Checked before it is written: what init writes, run loads.
    quadvtc_shared::config::Config::parse(&tuned.config_text, out)?;
    print!("{}", quadvtc_shared::run::tune::markdown(&tuned.search));
    std::fs::write(out, &tuned.config_text).with_context(|| format!("cannot write {}", out.display()))?;
    eprintln!(
        "quadvtc init --tune: wrote {}; margin {:+.3} (derived {:+.3}); {}",
        out.display(),
        tuned.search.best_margin,
        tuned.search.start_margin,
        targets_line(&tuned.search)
    );
    Ok(())
}
