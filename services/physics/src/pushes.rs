//! Pushes applied at their ticks: the world's schedule ([`WorldConfig::push_schedule`]) turned
//! into {W} velocity changes with the body's true heading and the simulated mass, applied to the
//! engine before its step, and written to `pushes.csv` as they happen (a line each, flushed: a
//! killed physics process loses none).

use crate::engine::PhysicsEngine;
use crate::sim::TruthState;
use nalgebra::Vector3;
use quadvtc_shared::world::pushes::ScheduledPush;
use quadvtc_shared::world::WorldConfig;
use std::io::Write;
use std::path::Path;

/// One push as applied.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AppliedPush {
    pub tick: u64,
    /// Simulated time, s.
    pub time: f64,
    /// The velocity change in {W}, m/s.
    pub dv: Vector3<f64>,
}

/// The header of `pushes.csv`.
pub const PUSHES_CSV_HEADER: &str = "tick,time_s,dv_x_mps,dv_y_mps,dv_z_mps";

/// See the module documentation.
pub struct PushDriver {
    schedule: Vec<ScheduledPush>,
    next: usize,
    /// The simulated robot's mass, kg (an impulse's Δv is impulse / mass).
    mass: f64,
    /// Where the pushes are written, and the file once the first is.
    log_path: Option<std::path::PathBuf>,
    log: Option<std::fs::File>,
    pub applied: Vec<AppliedPush>,
}

impl PushDriver {
    /// The pushes of `world` at step `dt` s, on a robot of `mass` kg. Random pushes are drawn
    /// up to the longest run a config allows, so that a run's pushes do not depend on its length.
    pub fn new(world: &WorldConfig, dt: f64, mass: f64) -> PushDriver {
        let horizon = quadvtc_shared::config::MAX_DURATION_S;
        PushDriver {
            schedule: world.push_schedule(horizon, dt),
            next: 0,
            mass,
            log_path: None,
            log: None,
            applied: Vec::new(),
        }
    }

    /// Write each push to `path` (a CSV with [`PUSHES_CSV_HEADER`], made at the first push) as
    /// it is applied.
    pub fn log_to(&mut self, path: &Path) {
        self.log_path = Some(path.to_path_buf());
    }

    /// A push asked for on the running stack, applied at `tick` (the next [`apply`](Self::apply)).
    pub fn live(&mut self, tick: u64, push: quadvtc_shared::world::pushes::Push) {
        self.schedule.insert(self.next, ScheduledPush { tick, push });
    }

    /// Whether the world pushes at all.
    pub fn any(&self) -> bool {
        !self.schedule.is_empty()
    }

    /// Apply the pushes of `tick` (the world at `truth`) to `engine`, before its step.
    pub fn apply(
        &mut self,
        tick: u64,
        truth: &TruthState,
        engine: &mut dyn PhysicsEngine,
    ) -> std::io::Result<Option<AppliedPush>> {
        let mut total = Vector3::zeros();
        let mut any = false;
        while self.next < self.schedule.len() && self.schedule[self.next].tick <= tick {
            let push = self.schedule[self.next].push;
            self.next += 1;
            let (_, _, yaw) = truth.body_attitude.euler_angles();
            total += Vector3::from(push.world_dv(yaw, self.mass));
            any = true;
        }
        if !any {
            return Ok(None);
        }
        engine.push(total);
        let applied = AppliedPush { tick, time: truth.time, dv: total };
        if let (None, Some(path)) = (&self.log, &self.log_path) {
            let mut file = std::fs::File::create(path)?;
            writeln!(file, "{PUSHES_CSV_HEADER}")?;
            self.log = Some(file);
        }
        if let Some(file) = &mut self.log {
            writeln!(file, "{tick},{:.6},{:.6},{:.6},{:.6}", truth.time, total.x, total.y, total.z)?;
            file.flush()?;
        }
        self.applied.push(applied);
        Ok(Some(applied))
    }
}
