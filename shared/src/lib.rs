//! quadvtc-shared: the robotics of quadvtc as plain, testable Rust.
//!
//! Everything here is pure computation with no IPC: the services in `services/` and the `quadvtc`
//! CLI are thin loops over these modules.
//!
//! Units are SI throughout (m, rad, s, N·m, kg); the paper's millimetres and degrees appear only
//! at the edges (CLI, config files, logs), converted where they are read or written. Frames are named in every doc comment;
//! see `docs/frames.md` for drawings.
//!
//! Folders by job, in the order one tick of data meets them:
//! - [`robot`]: the robot model loaded from a URDF (leg frames, link lengths, limits, masses);
//! - [`paper`]: the paper's math: [`paper::kinematics`] (modified D-H FK, eq. 1–8, geometric IK,
//!   eq. 9–19, the analytic foot Jacobian), [`paper::trajectory`] (quintic feet, eq. 20–27, and
//!   the gait schedule), [`paper::workspace`] (the Monte Carlo leg workspace, section 3.3, and
//!   gait feasibility), [`paper::posture`] (the leg-vector loop, eq. 28–31), [`paper::vtc`] (the
//!   per-joint PD law, eq. 32–34), [`paper::rng`] (a seedable generator: every random thing is
//!   reproducible);
//! - [`control`]: what the control nodes compute: [`control::estimator`] (Mahony attitude and
//!   leg-odometry height and velocity, from sensors only), [`control::command`] (velocity
//!   commands, scripted or live, ramped, limited and timed out), [`control::planner`] (schedule,
//!   start-up, posture, IK to joint set-points) with [`control::stance_load`],
//!   [`control::controller`] (the law with the safe damping fallback, and the blend back in
//!   after an outage), [`control::recovery`], [`control::frozen_sensor`] (a hung IMU told from a
//!   live one), and [`control::laws`] (the control laws a run can name, behind one trait);
//! - [`nodes`]: what a service does per tick as a plain struct, stepped with its inputs and the
//!   time; the service binaries are adapters around them;
//! - [`data`]: messages and recording: [`data::messages`] (the samples the processes exchange,
//!   defined once as iceoryx2 `ZeroCopySend` types; this crate links iceoryx2 for the derive and
//!   opens no IPC itself), [`data::record`] (the control path recorded, for replay),
//!   [`data::logs`] (`truth.csv` and `estimate.csv`, typed rows read by column name),
//!   [`data::stats`] (each service's stats file), [`data::background`] (files written by a thread
//!   off the control loop through a ring that outlives the process), [`data::drain`] and
//!   [`data::leftovers`] (what a dead writer's ring still held);
//! - [`config`]: the validated run configuration (`assets/quadvtc.toml`);
//! - [`world`]: the simulated world beyond the robot ([`world::terrain`], [`world::pushes`],
//!   payload and model errors), which only the simulator knows;
//! - [`run`]: run tooling: [`run::graph`] (the node graph declared once and its grouping into
//!   processes), [`run::options`] (clock, control law, viewer, process role), [`run::params`]
//!   (live parameters), [`run::derived`] (a configuration for any robot, derived from its URDF),
//!   [`run::metrics`] (a run's figures from ground truth), [`run::replay`],
//!   [`run::chain_profile`] (where a tick's time goes) and [`run::rerun_cli`].
//!
//! Import circles are checked module by module (`tests/tests/layers.rs`), not folder by folder:
//! the messages carry the control structs' types, and the config carries their gains.

pub mod config;
pub mod control;
pub mod data;
pub mod nodes;
pub mod paper;
pub mod robot;
pub mod run;
pub mod world;

pub use paper::kinematics::{JointAngles, LegLengths};
pub use robot::{LegId, RobotModel};
