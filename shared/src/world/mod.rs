//! The simulated world beyond the robot: the terrain, the pushes, a payload and the model errors
//! (masses, motor strength). Only the simulator knows these; the controller's model is the URDF's.
//!
//! Read from the config's `[terrain]`, `[[push]]`, `[pushes]`, `[payload]` and
//! `physics.mass_scale` / `physics.effort_scale` ([`crate::config`]); the default is the paper's
//! world: flat, rigid, nobody touching the robot.

pub mod pushes;
pub mod terrain;

use pushes::{Payload, Push, RandomPushes};
use terrain::Terrain;

/// The world a run simulates, SI: see the module documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldConfig {
    pub terrain: Terrain,
    /// Scripted pushes, in the file's order.
    pub pushes: Vec<Push>,
    pub random_pushes: Option<RandomPushes>,
    pub payload: Payload,
}

impl WorldConfig {
    /// The paper's world: flat ground of friction `friction`, no pushes, no payload.
    pub fn paper(friction: f64) -> WorldConfig {
        WorldConfig {
            terrain: Terrain::flat(friction),
            pushes: Vec::new(),
            random_pushes: None,
            payload: Payload::default(),
        }
    }

    /// Every push of a run of `duration` s at step `dt`, at its tick.
    pub fn push_schedule(&self, duration: f64, dt: f64) -> Vec<pushes::ScheduledPush> {
        pushes::schedule(&self.pushes, self.random_pushes, duration, dt)
    }
}
