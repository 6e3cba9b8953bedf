//! `quadvtc tune`: the derivation's robot-dependent settings searched for the widest margin on
//! the bounds of docs/robots.md (the search is `quadvtc_shared::run::tune`). Each candidate is
//! one VTC trot of the in-process stack on flat ground, the candidates of a step on `--jobs`
//! threads; what is kept depends only on their figures, so the result does not depend on
//! `--jobs`.

use crate::robustness_cmd::{fall_criteria, parallel, run_trial, Progress};
use anyhow::{Context, Result};
use quadvtc_shared::config::Engine;
use quadvtc_shared::robot::{LegId, RobotModel};
use quadvtc_shared::run::derived::{DerivedConfig, Rules};
use quadvtc_shared::run::metrics::{run_figures, swing_lifts, EstimateRow, TruthRow};
use quadvtc_shared::run::options::ControllerKind;
use quadvtc_shared::run::tune::{self, Figures, Search, Setting};
use std::path::{Path, PathBuf};

/// `quadvtc tune`'s and `quadvtc init --tune`'s search options.
#[derive(clap::Args, Debug, Clone)]
pub struct TuneArgs {
    /// Threads [default: all cores]
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Passes over the six settings (a pass that changes nothing ends the search)
    #[arg(long, default_value_t = 2)]
    pub passes: usize,
    /// Simulated seconds per candidate trot
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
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

/// One candidate's VTC trot and its figures.
fn evaluate(robot: &RobotModel, target: &TuneTarget<'_>, rules: &Rules, duration: f64) -> Figures {
    let refused = |e: anyhow::Error| Figures { refused: Some(format!("{e:#}")), ..Figures::default() };
    let mut config = match derived(robot, target, rules).and_then(|d| Ok(d.load(Path::new("(tune candidate)"))?)) {
        Ok(c) => c,
        Err(e) => return refused(e),
    };
    config.duration = duration;
    let trace = run_trial(robot, &config, ControllerKind::VTC);
    if let Some(why) = trace.refused {
        return Figures { refused: Some(why), ..Figures::default() };
    }
    let truth: Vec<TruthRow> = trace.rows.iter().map(TruthRow::from).collect();
    let estimate: Vec<EstimateRow> = trace.estimates.iter().map(EstimateRow::from).collect();
    let fall = fall_criteria(&config, robot);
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
    }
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
    let progress = Progress::new("tune", tune::candidates(args.passes));
    let search = tune::search(Rules::default(), args.passes, |batch| {
        parallel(jobs, batch, |rules| {
            let f = evaluate(&robot, target, rules, args.duration);
            progress.tick();
            f
        })
    });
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
        "# quadvtc configuration for {}, written by `quadvtc tune` ({} candidates, {} s VTC trots).\n# Its margin on the bounds of docs/robots.md: {:+.3} (the derived configuration's {:+.3}; 0 is at a bound).\n# Changed from the derivation: {}.\n# Values marked \"from the URDF\" were derived from the robot with those settings; edit any of them.\n\n",
        target.urdf.display(),
        search.tried.len(),
        args.duration,
        search.best_margin,
        search.start_margin,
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
        "# quadvtc tune: {}\n\nMargin {:+.3} (derived {:+.3}); {} candidates in {:.0} s. The config: tune.toml.\n\n{}",
        target.urdf.display(),
        tuned.search.best_margin,
        tuned.search.start_margin,
        tuned.search.tried.len(),
        started.elapsed().as_secs_f64(),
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
        "quadvtc init --tune: wrote {}; margin {:+.3} (derived {:+.3})",
        out.display(),
        tuned.search.best_margin,
        tuned.search.start_margin
    );
    Ok(())
}
