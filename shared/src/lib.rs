//! quadvtc-shared: the robotics of quadvtc as plain, testable Rust.
//!
//! Everything here is pure computation with no IPC: the services in `services/` and the `quadvtc`
//! CLI are thin loops over these modules.
//!
//! Units are SI throughout (m, rad, s, N·m, kg); the paper's millimetres and degrees appear only
//! at the edges (CLI, config files, logs), converted where they are read or written. Frames are named in every doc comment;
//! see `docs/frames.md` for drawings.
//!
//! Modules, in the order one tick of data meets them:
//! - [`robot`]: the robot model loaded from a URDF (leg frames, link lengths, limits, masses);
//! - [`kinematics`]: the paper's modified D-H forward kinematics (eq. 1–8), geometric inverse
//!   kinematics (eq. 9–19) and the analytic foot Jacobian;
//! - [`trajectory`]: quintic foot trajectories (eq. 20–27) and the trot schedule;
//! - [`workspace`]: the Monte Carlo leg workspace (section 3.3) and gait feasibility;
//! - [`posture`]: posture control from the leg-vector loop (eq. 28–31);
//! - [`vtc`]: virtual torque control, the per-joint PD law (eq. 32–34);
//! - [`laws`]: the control laws a run can name (VTC, the open-loop baseline) behind one trait;
//! - [`estimator`]: attitude (Mahony) and leg-odometry height/velocity from sensors only;
//! - [`command`]: velocity commands (scripted, live), ramped, limited and timed out;
//! - [`planner`]: trot schedule, start-up, posture control, IK to joint set-points;
//! - [`controller`]: the VTC step with the safe damping fallback, and the blend back in after an outage;
//! - [`frozen_sensor`]: telling a hung IMU from a live one;
//! - [`graph`]: the node graph declared once (inputs, outputs, lockstep order) and its grouping
//!   into processes;
//! - [`nodes`]: what a service does per tick as a plain struct, stepped with its inputs and the
//!   time (estimator, planner, controller); the service binaries are adapters around them;
//! - [`messages`]: the samples the processes exchange, defined once (iceoryx2 `ZeroCopySend`
//!   types; this crate links iceoryx2 for the derive, and opens no IPC itself);
//! - [`logs`]: `truth.csv` and `estimate.csv`, typed rows written and read by column name;
//! - [`background`]: those files and the recording written by a thread off the control loop,
//!   through a ring in shared memory that outlives the process;
//! - [`leftovers`]: what a dead writer's ring still held, written to its file by another process;
//! - [`record`]: the control path recorded (Sensors, Estimate, Setpoint, Command), for replay;
//! - [`stats`]: each service's stats file, typed once;
//! - [`chain_profile`]: where a tick's time goes, cut into its hand-offs and stages;
//! - [`metrics`]: the summary figures of a run, from ground truth;
//! - [`options`]: the choices a run is started with (clock, control law, viewer, process role);
//! - [`config`]: the validated run configuration (`assets/quadvtc.toml`);
//! - [`derived`]: a configuration for any robot, its robot-dependent values derived from the URDF;
//! - [`rng`]: a small seedable generator so every random thing is reproducible;
//! - [`rerun_cli`]: the rerun command line, to check the recordings the viewer writes.

pub mod background;
pub mod chain_profile;
pub mod command;
pub mod config;
pub mod controller;
pub mod derived;
pub mod drain;
pub mod estimator;
pub mod frozen_sensor;
pub mod graph;
pub mod kinematics;
pub mod laws;
pub mod leftovers;
pub mod logs;
pub mod messages;
pub mod metrics;
pub mod nodes;
pub mod options;
pub mod params;
pub mod planner;
pub mod posture;
pub mod record;
pub mod recovery;
pub mod replay;
pub mod rerun_cli;
pub mod rng;
pub mod robot;
pub mod stance_load;
pub mod stats;
pub mod trajectory;
pub mod vtc;
pub mod workspace;

pub use kinematics::{JointAngles, LegLengths};
pub use robot::{LegId, RobotModel};
