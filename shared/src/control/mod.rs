//! What the control nodes compute per tick, as plain structs: the estimator, the planner and its
//! stance load and velocity commands, the controller around its law, the recovery rules, the
//! fall and the crouch after it, the frozen-sensor check, and the control laws a run can name.

pub mod command;
pub mod controller;
pub mod estimator;
pub mod fall;
pub mod footholds;
pub mod frozen_sensor;
pub mod laws;
pub mod lean;
pub mod planner;
pub mod recovery;
pub mod stance_load;
pub mod sway;
