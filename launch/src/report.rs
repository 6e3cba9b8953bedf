//! `quadvtc report`: the paper's figures from our stack, each with the CSV it plots, and
//! `report.md` setting the paper's claims beside ours.

use crate::plot::{line_figure, workspace_figure, Series};
use crate::run::{run_once, RunRequest};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::Vector3;
use plotters::style::RGBColor;
use quadvtc_ipc::ControllerKind;
use quadvtc_shared::data::logs::{self, EstimateRecord, TruthRecord};
use quadvtc_shared::paper::kinematics::{foot_position_in_leg_frame, LegLengths};
use quadvtc_shared::paper::posture::NominalStance;
use quadvtc_shared::paper::trajectory::QuinticGait;
use quadvtc_shared::paper::workspace::{planned_foot_in_body, sample_workspace};
use quadvtc_shared::robot::LegId;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const BLUE: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(230, 110, 20);
const GREEN: RGBColor = RGBColor(44, 160, 44);
const RED: RGBColor = RGBColor(214, 39, 40);
const PURPLE: RGBColor = RGBColor(148, 103, 189);

fn write_csv(path: &Path, header: &str, rows: impl IntoIterator<Item = Vec<f64>>) -> Result<()> {
    let mut text = String::from(header);
    text.push('\n');
    for row in rows {
        let cells: Vec<String> = row.iter().map(|v| format!("{v:.6}")).collect();
        text += &cells.join(",");
        text.push('\n');
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// A run of the stack with a progress bar that follows its truth.csv.
fn run_with_progress(request: &RunRequest, kind: ControllerKind, dir: &Path, ticks: u64) -> Result<serde_json::Value> {
    let bar = ProgressBar::new(ticks);
    bar.set_style(
        ProgressStyle::with_template("{prefix:>4} [{bar:40}] {pos}/{len} ticks {elapsed}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_prefix(kind.to_string());
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let watcher = {
        let (bar, stop, truth) = (bar.clone(), stop.clone(), dir.join("truth.csv"));
        std::thread::spawn(move || {
            while !stop.load(std::sync::atomic::Ordering::SeqCst) {
                if let Ok(text) = std::fs::read(&truth) {
                    bar.set_position(text.iter().filter(|&&c| c == b'\n').count().saturating_sub(1) as u64);
                }
                std::thread::sleep(std::time::Duration::from_millis(200));
            }
        })
    };
    let result = run_once(request, Some(kind), Some(dir.to_path_buf()), None);
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    let _ = watcher.join();
    bar.set_position(ticks);
    bar.finish();
    let result = result?;
    if !result.failures.is_empty() {
        bail!("the {kind} run failed: {}", result.failures.join("; "));
    }
    Ok(result.summary)
}

/// The VTC run's lift of each foot, smallest–largest over its swings as a share of the step
/// height `H`, and whether every swing is within ±30 % of `H`.
fn swing_lift_claim(vtc: &serde_json::Value) -> String {
    let shares = &vtc["swing_lift"]["share_of_step_height"];
    let mut parts = Vec::new();
    let mut outside = Vec::new();
    for leg in ["lf", "rf", "lh", "rh"] {
        let (Some(min), Some(max)) = (shares[leg]["min"].as_f64(), shares[leg]["max"].as_f64()) else {
            return "not measured: a command or a gait restart moved the swing windows".to_string();
        };
        parts.push(format!("{leg} {min:.2}–{max:.2}"));
        if min < 0.7 || max > 1.3 {
            outside.push(leg);
        }
    }
    let verdict = if outside.is_empty() {
        "every swing within the band".to_string()
    } else {
        format!("outside the band: {} (docs/control.md)", outside.join(", "))
    };
    format!("{} of H = {} mm (VTC run); {verdict}", parts.join(", "), vtc["swing_lift"]["step_height_mm"])
}

fn git_revision() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

/// The report of `base`'s runs (its launch file, and its robot when it names one).
pub fn report(out: &Path, base: &RunRequest) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let launch_file = crate::launch_file::load_launch_file(&base.launch)?;
    let config = crate::launch_file::resolve_config(base)?;
    let robot = config.load_robot()?;

    // Fig. 11: the workspace of the right front leg, with the planned foot path.
    let leg = robot.leg(LegId::Rf);
    let points = sample_workspace(&leg.lengths, &leg.limits, config.workspace.samples, config.workspace.seed);
    let stance = NominalStance::below_hips(&robot, config.body_height);
    let trot = config.gait_schedule();
    let path: Vec<Vector3<f64>> = (0..200)
        .map(|k| {
            let t = config.gait.period * k as f64 / 200.0 - trot.phase_offset(LegId::Rf) * config.gait.period;
            leg.frame.point_to_leg(&planned_foot_in_body(&stance, &trot, LegId::Rf, t))
        })
        .collect();
    workspace_figure(&out.join("fig11_workspace.png"), &points, &path, LegId::Rf)?;
    write_csv(
        &out.join("fig11_workspace.csv"),
        "x_mm,y_mm,z_mm",
        points.iter().map(|p| vec![p.x * 1e3, p.y * 1e3, p.z * 1e3]),
    )?;
    eprintln!("report: fig11 done ({} samples)", points.len());

    // Fig. 12–15: the quintic trajectory at the paper's section-3.3 setting (S 30 mm, H 10 mm, T 2 s).
    let gait = QuinticGait { period: 2.0, ..config.gait };
    let samples: Vec<(f64, quadvtc_shared::paper::trajectory::FootSample)> = (0..=400)
        .map(|k| {
            let t = gait.period * k as f64 / 400.0;
            (t, if k == 400 { gait.sample(gait.period - 1e-9) } else { gait.sample(t) })
        })
        .collect();
    for (name, header, columns) in [
        ("fig12_foot_trajectory", "t_s,x_mm,z_mm", [0usize, 1, 2]),
        ("fig13_displacement", "t_s,x_mm,z_mm", [0, 1, 2]),
        ("fig14_velocity", "t_s,vx_mm_s,vz_mm_s", [0, 3, 4]),
        ("fig15_acceleration", "t_s,ax_mm_s2,az_mm_s2", [0, 5, 6]),
    ] {
        let rows = samples.iter().map(|(t, s)| {
            let all = [*t, s.x.pos * 1e3, s.z.pos * 1e3, s.x.vel * 1e3, s.z.vel * 1e3, s.x.acc * 1e3, s.z.acc * 1e3];
            columns.iter().map(|&c| all[c]).collect()
        });
        write_csv(&out.join(format!("{name}.csv")), header, rows)?;
    }
    let series = |f: fn(&quadvtc_shared::paper::trajectory::FootSample) -> f64, name: &'static str, color| Series {
        name,
        color,
        dashed: false,
        points: samples.iter().map(|(t, s)| (*t, f(s) * 1e3)).collect(),
    };
    line_figure(
        &out.join("fig12_foot_trajectory.png"),
        "Fig. 12 Foot trajectory (S = 30 mm, H = 10 mm, T = 2 s)",
        &[(
            "swing and stance",
            "x (mm)",
            "z (mm)",
            vec![Series {
                name: "foot path",
                color: BLUE,
                dashed: false,
                points: samples.iter().map(|(_, s)| (s.x.pos * 1e3, s.z.pos * 1e3)).collect(),
            }],
        )],
        (1000, 600),
    )?;
    line_figure(
        &out.join("fig13_displacement.png"),
        "Fig. 13 Foot displacement",
        &[
            ("(a) X direction", "t (s)", "x (mm)", vec![series(|s| s.x.pos, "x", BLUE)]),
            ("(b) Z direction", "t (s)", "z (mm)", vec![series(|s| s.z.pos, "z", ORANGE)]),
        ],
        (1000, 900),
    )?;
    line_figure(
        &out.join("fig14_velocity.png"),
        "Fig. 14 Foot velocity",
        &[
            ("(a) X direction", "t (s)", "vx (mm/s)", vec![series(|s| s.x.vel, "vx", BLUE)]),
            ("(b) Z direction", "t (s)", "vz (mm/s)", vec![series(|s| s.z.vel, "vz", ORANGE)]),
        ],
        (1000, 900),
    )?;
    line_figure(
        &out.join("fig15_acceleration.png"),
        "Fig. 15 Foot acceleration",
        &[
            ("(a) X direction", "t (s)", "ax (mm/s²)", vec![series(|s| s.x.acc, "ax", BLUE)]),
            ("(b) Z direction", "t (s)", "az (mm/s²)", vec![series(|s| s.z.acc, "az", ORANGE)]),
        ],
        (1000, 900),
    )?;
    eprintln!("report: fig12-15 done");

    // The 10-s trot, VTC and OLC, on the four-process stack.
    let request = RunRequest { viewer: Some(quadvtc_shared::run::options::ViewerMode::None), ..base.clone() };
    let ticks = (launch_file.duration_s.unwrap_or(config.duration) * config.control_rate).round() as u64;
    let runs_dir = out.join("runs");
    let vtc_dir = runs_dir.join("vtc");
    let olc_dir = runs_dir.join("olc");
    let vtc = run_with_progress(&request, ControllerKind::VTC, &vtc_dir, ticks)?;
    let olc = run_with_progress(&request, ControllerKind::OLC, &olc_dir, ticks)?;
    std::fs::write(out.join("summary_vtc.json"), serde_json::to_string_pretty(&vtc)? + "\n")?;
    std::fs::write(out.join("summary_olc.json"), serde_json::to_string_pretty(&olc)? + "\n")?;

    let vt = logs::read_truth(&vtc_dir.join("truth.csv"))?;
    let ot = logs::read_truth(&olc_dir.join("truth.csv"))?;
    let ve = logs::read_estimates(&vtc_dir.join("estimate.csv"))?;
    let oe = logs::read_estimates(&olc_dir.join("estimate.csv"))?;

    // Fig. 18: side view of the body and the feet over the first 5 s of the VTC trot.
    let first5: Vec<&TruthRecord> = vt.iter().filter(|r| r.time_s <= 5.0).collect();
    write_csv(
        &out.join("fig18_trot.csv"),
        "t_s,body_x_m,body_z_m,lf_x_m,lf_z_m,rf_x_m,rf_z_m,lh_x_m,lh_z_m,rh_x_m,rh_z_m",
        first5.iter().map(|r| {
            let mut row = vec![r.time_s, r.position_m[0], r.position_m[2]];
            for foot in &r.feet_m {
                row.extend([foot[0], foot[2]]);
            }
            row
        }),
    )?;
    // Side view (x, z in mm) of the body or of foot `leg`.
    let side = |leg: Option<usize>, name: &'static str, color| Series {
        name,
        color,
        dashed: false,
        points: first5.iter().map(|r| leg.map_or(r.position_m, |l| r.feet_m[l])).map(|p| (p[0], p[2] * 1e3)).collect(),
    };
    line_figure(
        &out.join("fig18_trot.png"),
        "Fig. 18 Trot, first 5 s (VTC, side view, from ground truth)",
        &[
            ("body origin", "x (m)", "z (mm)", vec![side(None, "body", BLUE)]),
            (
                "feet (sphere centres)",
                "x (m)",
                "z (mm)",
                vec![
                    side(Some(0), "lf", RED),
                    side(Some(1), "rf", ORANGE),
                    side(Some(2), "lh", GREEN),
                    side(Some(3), "rh", PURPLE),
                ],
            ),
        ],
        (1200, 900),
    )?;

    // Fig. 19–21: attitude, VTC against OLC, truth solid and the estimate dashed.
    type Angle<T> = fn(&T) -> f64;
    let figures: [(u32, &str, Angle<TruthRecord>, Angle<EstimateRecord>); 3] = [
        (19, "pitch", |r| r.pitch_deg, |r| r.pitch_deg),
        (20, "roll", |r| r.roll_deg, |r| r.roll_deg),
        (21, "yaw", |r| r.yaw_deg, |r| r.yaw_deg),
    ];
    for (fig, name, truth_angle, estimate_angle) in figures {
        let n = vt.len().min(ot.len()).min(ve.len()).min(oe.len());
        write_csv(
            &out.join(format!("fig{fig}_{name}.csv")),
            &format!("t_s,vtc_truth_{name}_deg,vtc_estimate_{name}_deg,olc_truth_{name}_deg,olc_estimate_{name}_deg"),
            (0..n).map(|i| {
                vec![
                    vt[i].time_s,
                    truth_angle(&vt[i]),
                    estimate_angle(&ve[i]),
                    truth_angle(&ot[i]),
                    estimate_angle(&oe[i]),
                ]
            }),
        )?;
        let t = |rows: &[TruthRecord], label: &'static str, color| Series {
            name: label,
            color,
            dashed: false,
            points: rows.iter().take(n).map(|r| (r.time_s, truth_angle(r))).collect(),
        };
        let e = |rows: &[EstimateRecord], label: &'static str, color| Series {
            name: label,
            color,
            dashed: true,
            points: rows.iter().take(n).map(|r| (r.time_s, estimate_angle(r))).collect(),
        };
        line_figure(
            &out.join(format!("fig{fig}_{name}.png")),
            &format!(
                "Fig. {fig} {} angle: VTC against OLC (10-s trot)",
                [("pitch", "Pitch"), ("roll", "Roll"), ("yaw", "Yaw")]
                    .iter()
                    .find(|p| p.0 == name)
                    .map(|p| p.1)
                    .unwrap_or(name)
            ),
            &[(
                "truth solid, estimate dashed",
                "t (s)",
                &format!("{name} (deg)"),
                vec![
                    t(&vt, "VTC truth", BLUE),
                    e(&ve, "VTC estimate", BLUE),
                    t(&ot, "OLC truth", RED),
                    e(&oe, "OLC estimate", RED),
                ],
            )],
            (1200, 650),
        )?;
    }
    eprintln!("report: fig18-21 done");

    // report.md: the paper's claims beside ours.
    let fk1 =
        foot_position_in_leg_frame(&LegLengths::PAPER, &Vector3::new(0.0, 30f64.to_radians(), -60f64.to_radians()))
            * 1e3;
    let fk2 = foot_position_in_leg_frame(
        &LegLengths::PAPER,
        &Vector3::new(45f64.to_radians(), 60f64.to_radians(), -30f64.to_radians()),
    ) * 1e3;
    let f = |s: &serde_json::Value, k: &str| s[k].as_f64().unwrap_or(f64::NAN);
    let mut md = String::new();
    writeln!(md, "# quadvtc report\n")?;
    let config_from = match &base.urdf {
        Some(urdf) => format!(
            "derived from `{}`{}",
            urdf.display(),
            base.config.as_ref().map(|c| format!(" with `{}` over it", c.display())).unwrap_or_default()
        ),
        None => format!("`{}`", config.file.display()),
    };
    writeln!(
        md,
        "Revision `{}`; launch file `{}`; config {config_from} (each run's `config.toml` beside its summary).\n",
        git_revision(),
        base.launch.display()
    )?;
    writeln!(
        md,
        "Run settings: S = {:.0} mm, H = {:.0} mm, T = {} s, duty {}, {} s with {} s start-up, {} Hz, lockstep clock, four processes over iceoryx2; \
         attitude figures from ground truth over the walking phase.\n",
        config.gait.step_length * 1e3,
        config.gait.step_height * 1e3,
        config.gait.period,
        config.gait.duty,
        f(&vtc, "duration_s"),
        config.startup,
        config.control_rate
    )?;
    writeln!(md, "| claim | paper | ours |\n|---|---|---|")?;
    writeln!(md, "| FK (0°, 30°, −60°) | (190.5256, 43.9, 0) mm | ({:.4}, {:.4}, {:.4}) mm |", fk1.x, fk1.y, fk1.z)?;
    writeln!(
        md,
        "| FK (45°, 60°, −30°) | (75.2099, 137.2938, −150.2628) mm | ({:.4}, {:.4}, {:.4}) mm |",
        fk2.x, fk2.y, fk2.z
    )?;
    writeln!(
        md,
        "| VTC pitch within 3° (Fig. 19) | ≤ 3° | max \\|pitch\\| {:.2}°, p2p {:.2}° |",
        f(&vtc, "pitch_max_abs_deg"),
        f(&vtc, "pitch_p2p_deg")
    )?;
    writeln!(
        md,
        "| VTC roll within 0–1° (Fig. 20) | ≤ 1° | max \\|roll\\| {:.2}°, p2p {:.2}° |",
        f(&vtc, "roll_max_abs_deg"),
        f(&vtc, "roll_p2p_deg")
    )?;
    writeln!(
        md,
        "| VTC yaw change minimal (Fig. 21) | smallest of the three | drift {:.2}° (OLC {:.2}°) |",
        f(&vtc, "yaw_drift_deg"),
        f(&olc, "yaw_drift_deg")
    )?;
    writeln!(
        md,
        "| VTC/OLC pitch p2p | < 1 (\"significant\") | {:.2} ({:.2}° / {:.2}°) |",
        f(&vtc, "pitch_p2p_deg") / f(&olc, "pitch_p2p_deg"),
        f(&vtc, "pitch_p2p_deg"),
        f(&olc, "pitch_p2p_deg")
    )?;
    writeln!(
        md,
        "| VTC/OLC roll p2p | < 1 (\"especially significant\") | {:.2} ({:.2}° / {:.2}°) |",
        f(&vtc, "roll_p2p_deg") / f(&olc, "roll_p2p_deg"),
        f(&vtc, "roll_p2p_deg"),
        f(&olc, "roll_p2p_deg")
    )?;
    writeln!(
        md,
        "| walks steadily forward | no visible deviation | travel {:.3} m of ideal {:.3} m (VTC), {:.3} m (OLC) |",
        f(&vtc, "travel_m"),
        f(&vtc, "ideal_travel_m"),
        f(&olc, "travel_m")
    )?;
    writeln!(
        md,
        "| (ours) estimator attitude error | — | {:.2}° RMS (VTC run) |",
        f(&vtc, "estimator_attitude_rmse_deg")
    )?;
    writeln!(md, "| (ours) every swing lifts its foot H ± 30 % | — | {} |", swing_lift_claim(&vtc))?;
    writeln!(md, "\n## Figures\n")?;
    for fig in [
        "fig11_workspace",
        "fig12_foot_trajectory",
        "fig13_displacement",
        "fig14_velocity",
        "fig15_acceleration",
        "fig18_trot",
        "fig19_pitch",
        "fig20_roll",
        "fig21_yaw",
    ] {
        writeln!(md, "- `{fig}.png` (data: `{fig}.csv`)\n\n  ![{fig}]({fig}.png)\n")?;
    }
    writeln!(
        md,
        "Fig. 12–15 use T = 2 s, as the paper's section 3.3 does; the walk uses the configured T = {} s.",
        config.gait.period
    )?;
    let md_path: PathBuf = out.join("report.md");
    std::fs::write(&md_path, md)?;
    println!("wrote {}", md_path.display());
    Ok(())
}
