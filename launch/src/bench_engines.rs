//! `quadvtc bench --only engines`: rapier and MuJoCo on the same launch file in one bench run —
//! each engine's physics step (the in-process run's mean physics compute per tick) and its
//! lockstep real-time factor in four processes and in one, and in four processes handing on
//! through WaitSets instead of doorbells; and MuJoCo's step with point contacts beside its
//! ground's torsional friction, interleaved, when the config has one (docs/engines.md).

use crate::bench_runs::{in_process_run, stack_run, Spread};
use crate::run::RunRequest;
use anyhow::Result;
use quadvtc_shared::config::Engine;
use quadvtc_shared::run::options::{Handoff, ViewerMode};
use std::path::Path;

/// One row of the table.
pub struct EngineRow {
    pub case: String,
    pub layout: String,
    pub text: String,
    pub figures: serde_json::Value,
}

pub struct EngineFigures {
    pub rows: Vec<EngineRow>,
    pub raw: serde_json::Value,
}

/// Each engine this build has, `repeats` times, interleaved (rapier, mujoco, rapier, ...) so that
/// a host that slows down in the middle slows both.
pub fn bench_engines(base: &RunRequest, out: &Path, repeats: usize, duration: f64) -> Result<EngineFigures> {
    let engines: Vec<Engine> =
        Engine::ALL.into_iter().filter(|e| *e != Engine::Mujoco || quadvtc_physics::engine::MUJOCO_BUILT).collect();
    let mut runs: Vec<(Vec<_>, Vec<_>, Vec<_>)> =
        engines.iter().map(|_| (Vec::new(), Vec::new(), Vec::new())).collect();
    // The torsional friction's cost, as a ratio in the same run: MuJoCo's step again with point
    // contacts, right after the torsional one.
    let torsional = crate::launch_file::resolve_config(base)?.physics.torsional_friction_per_mu;
    let compare_point_contacts = engines.contains(&Engine::Mujoco) && torsional > 0.0;
    let mut point_contacts = Vec::new();
    for r in 0..repeats {
        for (k, engine) in engines.iter().enumerate() {
            let request = RunRequest { engine: Some(*engine), record: Some(false), ..base.clone() };
            runs[k].0.push(in_process_run(&request, &out.join(format!("engine-{engine}-single-{r}")), duration)?);
            if *engine == Engine::Mujoco && compare_point_contacts {
                let point = RunRequest { torsional_friction_per_mu_m: Some(0.0), ..request.clone() };
                point_contacts.push(in_process_run(&point, &out.join(format!("engine-mujoco-point-{r}")), duration)?);
            }
            runs[k].1.push(stack_run(
                &request,
                &out.join(format!("engine-{engine}-multi-{r}")),
                ViewerMode::None,
                duration,
            )?);
            // The same four processes handing on through WaitSets: what the doorbells take off.
            let waitsets = RunRequest { handoff: Some(Handoff::WaitSet), ..request.clone() };
            runs[k].2.push(stack_run(
                &waitsets,
                &out.join(format!("engine-{engine}-multi-waitset-{r}")),
                ViewerMode::None,
                duration,
            )?);
        }
    }
    let (mut rows, mut raw) = (Vec::new(), serde_json::Map::new());
    let one = "one process, the launcher's CPUs".to_string();
    let mut steps = Vec::new();
    for (engine, (single, multi, waitsets)) in engines.iter().zip(&runs) {
        let step = Spread::of(&single.iter().map(|s| s.mean_compute_us).collect::<Vec<_>>());
        let rtf = |v: &[quadvtc_shared::data::stats::PhysicsStats]| {
            Spread::of(&v.iter().map(|s| duration / s.wall_s).collect::<Vec<_>>())
        };
        let (rtf_one, rtf_four, rtf_waitsets) = (rtf(single), rtf(multi), rtf(waitsets));
        rows.push(EngineRow {
            case: format!("{engine}: physics step alone, mean"),
            layout: one.clone(),
            text: step.text(1, "µs"),
            figures: serde_json::json!({ "step_us": step }),
        });
        rows.push(EngineRow {
            case: format!("{engine}: lockstep {duration} s trot, real-time factor, one process"),
            layout: one.clone(),
            text: rtf_one.text(1, "x"),
            figures: serde_json::json!({ "realtime_factor": rtf_one }),
        });
        rows.push(EngineRow {
            case: format!("{engine}: lockstep {duration} s trot, real-time factor, four processes"),
            layout: "the launch file's placement".into(),
            text: rtf_four.text(1, "x"),
            figures: serde_json::json!({ "realtime_factor": rtf_four }),
        });
        rows.push(EngineRow {
            case: format!("{engine}: lockstep {duration} s trot, real-time factor, four processes, WaitSet hand-offs"),
            layout: "the launch file's placement".into(),
            text: rtf_waitsets.text(1, "x"),
            figures: serde_json::json!({ "realtime_factor": rtf_waitsets }),
        });
        let gain = rtf_four.median / rtf_waitsets.median;
        rows.push(EngineRow {
            case: format!("{engine}: four processes, doorbell / WaitSet real-time factor, medians"),
            layout: "the launch file's placement".into(),
            text: format!("{gain:.2}"),
            figures: serde_json::json!({ "ratio": gain }),
        });
        steps.push(step.median);
        if *engine == Engine::Mujoco && compare_point_contacts {
            let point = Spread::of(&point_contacts.iter().map(|s| s.mean_compute_us).collect::<Vec<_>>());
            rows.push(EngineRow {
                case: "mujoco, point contacts (torsional friction 0): physics step alone, mean".into(),
                layout: one.clone(),
                text: point.text(1, "µs"),
                figures: serde_json::json!({ "step_us": point }),
            });
            let ratio = step.median / point.median;
            rows.push(EngineRow {
                case: format!(
                    "mujoco: torsional friction ({torsional} m per μ) / point contacts physics step, medians"
                ),
                layout: one.clone(),
                text: format!("{ratio:.2}"),
                figures: serde_json::json!({ "ratio": ratio }),
            });
            raw.insert("mujoco_point_contacts".into(), serde_json::json!({ "single": point_contacts }));
        }
        raw.insert(
            engine.name().into(),
            serde_json::json!({ "single": single, "multi": multi, "multi_waitset": waitsets }),
        );
    }
    if steps.len() == 2 {
        let ratio = steps[1] / steps[0];
        rows.push(EngineRow {
            case: "mujoco / rapier physics step, medians".into(),
            layout: one,
            text: format!("{ratio:.2}"),
            figures: serde_json::json!({ "ratio": ratio }),
        });
    } else {
        rows.push(EngineRow {
            case: "mujoco: not in this build (scripts/install-mujoco.sh, --features quadvtc/mujoco)".into(),
            layout: one,
            text: "-".into(),
            figures: serde_json::Value::Null,
        });
    }
    Ok(EngineFigures { rows, raw: serde_json::Value::Object(raw) })
}
