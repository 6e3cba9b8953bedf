//! The command line: every command, its arguments and their help, declared once (clap), and
//! what several commands share (the robot they load, the assets they default to). Each command's
//! body is in a file of its own (`leg_cmd.rs`, `workspace_cmd.rs`, `run_cmd.rs`, ...).

use crate::{run, soak};
use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};
use quadvtc_shared::robot::{LegId, RobotModel};
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(
    name = "quadvtc",
    version,
    about = "Quadruped trot with virtual torque control: leg kinematics, workspace and the control stack"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

/// Which frame positions are given in.
#[derive(Clone, Copy, ValueEnum, PartialEq)]
pub(crate) enum Frame {
    /// The paper's leg base frame {0}: origin on the side-swing axis, x0 along the straight leg
    /// (down), y0 outward along the hip axis, z0 along the side-swing axis.
    Leg,
    /// The frame of the URDF's root link (body): x forward, y left, z up.
    Body,
}

/// Which convention joint angles are given in.
#[derive(Clone, Copy, ValueEnum, PartialEq)]
pub(crate) enum Angles {
    /// The paper's θ1 (side swing, + outward), θ2 (hip, + foot backward), θ3 (knee, ≤ 0 bent).
    Paper,
    /// The URDF's joint angles (about each joint's own axis); equal to the paper's for the shipped robot.
    Urdf,
}

#[derive(clap::Args)]
pub(crate) struct RobotArgs {
    /// The robot's URDF [default: assets/quadvtc.urdf]
    #[arg(long, value_name = "PATH")]
    pub(crate) urdf: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) packages: PackagePath,
}

/// Where `package://NAME/…` meshes are.
#[derive(clap::Args, Debug, Clone, Default)]
pub(crate) struct PackagePath {
    /// A folder holding ROS packages (or one package's folder) for the URDF's `package://` meshes,
    /// searched before ROS_PACKAGE_PATH; may be given more than once
    #[arg(long = "package-path", value_name = "DIR")]
    pub(crate) dirs: Vec<PathBuf>,
}

#[derive(clap::Args)]
pub(crate) struct LegArgs {
    /// Which leg: lf, rf, lh or rh
    #[arg(long, default_value = "lf", value_parser = parse_leg)]
    pub(crate) leg: LegId,
    /// Frame of the foot position
    #[arg(long, value_enum, default_value_t = Frame::Leg)]
    pub(crate) frame: Frame,
    /// Convention of the joint angles
    #[arg(long, value_enum, default_value_t = Angles::Paper)]
    pub(crate) angles: Angles,
    /// Print one JSON object instead of text
    #[arg(long)]
    pub(crate) json: bool,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// Forward kinematics: joint angles (degrees) to the foot position (mm), paper eq. 8.
    ///
    /// Example: `quadvtc fk --deg 0 30 -60` prints (190.5256, 43.9000, 0.0000) mm, the paper's check value.
    Fk {
        /// Side-swing, hip and knee angles in degrees
        #[arg(long, num_args = 3, allow_negative_numbers = true, value_names = ["SIDE", "HIP", "KNEE"], required = true)]
        deg: Vec<f64>,
        #[command(flatten)]
        leg: LegArgs,
        #[command(flatten)]
        robot: RobotArgs,
    },
    /// Inverse kinematics: a foot position (mm) to joint angles (degrees), paper eq. 9–19.
    ///
    /// The knee branch is the paper's (θ3 ≤ 0, knee behind the foot). An unreachable target, or one
    /// outside the joint limits, exits with code 2 and a one-line reason.
    Ik {
        /// Foot position x, y, z in millimetres
        #[arg(long, num_args = 3, allow_negative_numbers = true, value_names = ["X", "Y", "Z"], required = true)]
        mm: Vec<f64>,
        #[command(flatten)]
        leg: LegArgs,
        #[command(flatten)]
        robot: RobotArgs,
    },
    /// Monte Carlo leg workspace (paper section 3.3, Fig. 11) and the feasibility of the configured gait.
    ///
    /// Writes DIR/workspace.csv (joint angles in degrees, foot position in mm, leg frame {0}) and
    /// DIR/workspace.png (3D projection, XY, XZ, YZ), and prints the bounding box (mm) and the
    /// smallest joint-limit margin (degrees) of the configured step over a whole trot cycle.
    Workspace {
        /// Number of random joint configurations [default: the config's workspace.samples]
        #[arg(long)]
        samples: Option<usize>,
        /// Seed of the sampler [default: the config's workspace.seed]
        #[arg(long)]
        seed: Option<u64>,
        /// Output directory
        #[arg(long, default_value = "runs/workspace", value_name = "DIR")]
        out: PathBuf,
        /// Which leg to sample (the paper shows the right front)
        #[arg(long, default_value = "rf", value_parser = parse_leg)]
        leg: LegId,
        /// Run configuration (gait, stance) [default: assets/quadvtc.toml]
        #[arg(long, value_name = "PATH")]
        config: Option<PathBuf>,
        /// Robot URDF [default: the config's robot.urdf]
        #[arg(long, value_name = "PATH")]
        urdf: Option<PathBuf>,
        #[command(flatten)]
        packages: PackagePath,
    },
    /// Run the full stack: physics, estimator, planner and controller as separate processes over iceoryx2.
    ///
    /// Writes DIR/summary.json, truth.csv, estimate.csv and each service's log and stats, and
    /// prints the summary. Exits non-zero, naming the process, if any service failed.
    Run {
        /// Launch file: processes, config, clock, duration
        #[arg(long, value_name = "PATH")]
        launch: Option<PathBuf>,
        /// The control law [default: the launch file's]
        #[arg(long, value_parser = quadvtc_ipc::args::law_parser())]
        controller: Option<quadvtc_ipc::ControllerKind>,
        #[command(flatten)]
        robot: RobotChoice,
        /// Clock: lockstep or realtime [default: the launch file's]
        #[arg(long)]
        clock: Option<quadvtc_ipc::Clock>,
        /// Run length, s [default: the launch file's, else the config's]
        #[arg(long)]
        duration: Option<f64>,
        /// Run directory [default: runs/<timestamp>-<controller>]
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Run vtc and olc on the same settings into DIR/vtc and DIR/olc, and write DIR/comparison.json
        /// (and, with the viewer saving and the rerun CLI installed, DIR/compare.rrd holding both runs)
        #[arg(long)]
        compare: bool,
        /// Viewer: save (RUN_DIR/run.rrd), spawn, connect=URL or none [default: the launch file's]
        #[arg(long, value_name = "MODE")]
        viewer: Option<quadvtc_shared::run::options::ViewerMode>,
        /// Step the same nodes in this one process instead (lockstep, no viewer): the same
        /// truth.csv, byte for byte; the baseline of the benchmarks
        #[arg(long, conflicts_with = "compare")]
        in_process: bool,
        /// Add the network bridge (zenoh), listening on ENDPOINT: the estimate, set-points,
        /// telemetry and truth out, velocity commands in (`quadvtc remote`). tcp/127.0.0.1:PORT
        /// serves this host only; for other hosts quic/0.0.0.0:PORT with --bridge-config
        /// (docs/security.md)
        #[arg(long, value_name = "ENDPOINT", conflicts_with = "in_process")]
        bridge: Option<String>,
        /// The bridge's security: its certificate, how peers authenticate, who may read and
        /// steer (made by `quadvtc bridge keys --out DIR`: DIR/bridge/bridge.toml)
        #[arg(long, value_name = "FILE", requires = "bridge")]
        bridge_config: Option<PathBuf>,
        /// Let the bridge listen on plain TCP beyond loopback (no encryption, no authentication):
        /// anyone who reaches the port may read and steer (said in the log and the summary)
        #[arg(long, requires = "bridge")]
        insecure: bool,
        /// Do not record the control path into RUN_DIR/record/ (the launch file's `record`;
        /// on by default, ~1.3 MB per simulated second, for `quadvtc replay`)
        #[arg(long)]
        no_record: bool,
        /// How a lockstep chain hands each tick to the next process: doorbell (a semaphore
        /// event) or waitset (the topic's socket event on a WaitSet, as real time) [default:
        /// doorbell]
        #[arg(long, value_name = "HOW", conflicts_with = "in_process")]
        handoff: Option<quadvtc_shared::run::options::Handoff>,
    },
    /// Reproduce the paper's figures (Fig. 11–15, 18–21) with their CSVs and a claims table (report.md).
    ///
    /// Runs the 10-s trot with VTC and with OLC on the full stack (a progress bar each).
    Report {
        /// Output directory
        #[arg(long, default_value = "runs/report", value_name = "DIR")]
        out: PathBuf,
        /// Launch file [default: launch/trot.toml]
        #[arg(long, value_name = "PATH")]
        launch: Option<PathBuf>,
        #[command(flatten)]
        robot: RobotChoice,
    },
    /// Benchmarks: IPC hops (same core, different cores), the lockstep trot in four processes and
    /// in one, the same nodes in four, two and one processes (grouping), the whole tick, the physics step, the viewer's cost, the real-time stack, the network bridge's cost and round trip.
    ///
    /// Every case is repeated (--repeats) and shown as min / median / max with the placement it
    /// ran on; comparisons are ratios within the run. Prints a table and writes DIR/bench.json
    /// (with the machine: CPUs, model, kernel). With --against an earlier bench.json it also says
    /// which figures held on this second run.
    Bench {
        /// Which: ipc, single, engines, grouping, viewer, record, realtime, bridge or all
        #[arg(long, default_value = "all")]
        only: String,
        /// Simulated seconds of each real-time run
        #[arg(long, default_value_t = 60.0)]
        realtime_duration: f64,
        /// Repetitions of each case (the median is compared)
        #[arg(long, default_value_t = 3)]
        repeats: usize,
        /// Simulated seconds per run
        #[arg(long, default_value_t = 10.0)]
        duration: f64,
        /// Measured round trips per hop case (after a warm-up of 500)
        #[arg(long, default_value_t = 20_000)]
        hop_rounds: usize,
        /// Output directory
        #[arg(long, default_value = "runs/bench", value_name = "DIR")]
        out: PathBuf,
        /// Launch file [default: launch/trot.toml]
        #[arg(long, value_name = "PATH")]
        launch: Option<PathBuf>,
        /// An earlier run's bench.json: after the table, each figure's median against that run's
        /// (same case, same placement), and which moved by more than 15 %
        #[arg(long, value_name = "FILE")]
        against: Option<PathBuf>,
        #[command(flatten)]
        robot: RobotChoice,
    },
    /// The survival map: for each axis (pushes at 8 gait phases, slopes, steps, rough ground,
    /// payloads, low friction, mass), the largest magnitude each control law survives, by bisection.
    ///
    /// Each trial is one run of the in-process stack (ended once the robot has fallen), on
    /// `--jobs` threads; the result does not depend on `--jobs`. Writes DIR/robustness.json,
    /// robustness.md (the table) and plots. `--shard I/N` runs every N-th bisection from the I-th;
    /// `quadvtc robustness merge DIR... --out DIR` joins the shards (docs/robustness.md).
    #[command(args_conflicts_with_subcommands = true)]
    Robustness {
        #[command(subcommand)]
        merge: Option<crate::robustness_cmd::RobustnessAction>,
        #[command(flatten)]
        args: crate::robustness_cmd::RobustnessArgs,
        #[command(flatten)]
        robot: RobotChoice,
    },
    /// Push the robot of a running stack (the newest, or --run ID) once: a change of its whole
    /// velocity, applied at the next tick physics steps and written to the run's pushes.csv.
    ///
    /// Example: `quadvtc push --vy-mps 0.3` (sideways, to the body's left).
    Push(crate::push_cmd::PushArgs),
    /// Soak: the real-time stack with the viewer saving, each process on the CPUs its launch file names, for N minutes.
    ///
    /// Reports sequence gaps, deadline misses, latency, each process's RSS over time, the
    /// iceoryx2 files left after exit, whether every recording file verifies (`rerun rrd
    /// verify`), and what the host took (physics's schedule slips, steal time); writes
    /// DIR/soak.json and DIR/soak.md. Exits non-zero when a criterion fails (gaps > 0, misses >
    /// 0.1 %, RSS growth > 5 %, files left, a recording file incomplete).
    Soak {
        /// Minutes of real time
        #[arg(long, default_value_t = 10.0)]
        minutes: f64,
        /// Output directory
        #[arg(long, default_value = "runs/soak", value_name = "DIR")]
        out: PathBuf,
        /// Viewer: save (the default: the soak includes the recording), none, connect=URL
        #[arg(long, default_value = "save", value_name = "MODE")]
        viewer: quadvtc_shared::run::options::ViewerMode,
        /// Launch file [default: launch/trot.toml]
        #[arg(long, value_name = "PATH")]
        launch: Option<PathBuf>,
        /// A CPU hog beside the stack for the whole soak (a busy loop at normal priority):
        /// `viewer-cpu` pinned to the CPUs the launch file gives the viewer, `unpinned` wherever
        /// the kernel puts it
        #[arg(long, value_name = "WHERE")]
        hog: Option<soak::Hog>,
        #[command(flatten)]
        robot: RobotChoice,
    },
    /// The far end of `quadvtc bench --only ipc` (started by it).
    #[command(hide = true)]
    IpcPeer {
        #[arg(long)]
        transport: String,
        #[arg(long)]
        size: usize,
        #[arg(long)]
        count: usize,
        #[arg(long)]
        run_id: String,
        #[arg(long, default_value = "")]
        socket: String,
        #[arg(long)]
        cpu: Option<usize>,
    },
    /// Send a velocity command to a running stack (the newest, or --run ID): once, or held for
    /// --for-s seconds. With no command for the config's command.timeout_s the robot stands.
    ///
    /// Example: `quadvtc send --vx-mps 0.05 --yaw-rate-dps 10 --for-s 5`.
    Send {
        /// The run to steer [default: the newest running one]
        #[arg(long, value_name = "ID")]
        run: Option<String>,
        #[command(flatten)]
        command: CommandArgs,
    },
    /// Drive a running stack from the keyboard (the newest, or --run ID): arrows or WASD for
    /// speed and turn, Q/E sideways, space to stand; shows the command, what the planner steps
    /// with and the estimate. Quitting (Esc, Ctrl-C) or killing it stands the robot through the
    /// command timeout.
    Teleop {
        /// The run to drive [default: the newest running one; with --connect, the bridge's]
        #[arg(long, value_name = "ID")]
        run: Option<String>,
        /// Drive a stack on another host through its bridge (`quadvtc run --bridge ENDPOINT`),
        /// e.g. quic/192.168.1.20:7447
        #[arg(long, value_name = "ENDPOINT")]
        connect: Option<String>,
        /// This peer's identity for the bridge (a directory made by `quadvtc bridge keys`)
        #[arg(long, value_name = "DIR", requires = "connect")]
        identity: Option<PathBuf>,
    },
    /// The network bridge's keys and certificates (docs/security.md).
    Bridge {
        #[command(subcommand)]
        action: BridgeAction,
    },
    /// A stack reached only through its network bridge (`quadvtc run --bridge ENDPOINT`), on this
    /// host or another: read its topics, steer it.
    ///
    /// Example: `quadvtc remote --connect tcp/127.0.0.1:7447 echo estimate --count 10`.
    Remote {
        /// The bridge's endpoint, e.g. quic/192.168.1.20:7447 or tcp/127.0.0.1:7447
        #[arg(long, value_name = "ENDPOINT")]
        connect: String,
        /// This peer's identity for the bridge (a directory made by `quadvtc bridge keys`,
        /// copied to this host); none for a loopback or --insecure bridge
        #[arg(long, value_name = "DIR")]
        identity: Option<PathBuf>,
        /// The run [default: the first the bridge is heard of]
        #[arg(long, value_name = "ID")]
        run: Option<String>,
        #[command(subcommand)]
        action: RemoteAction,
    },
    /// Replay a run's recorded control path through the nodes (estimator, planner, controller)
    /// in one process, open loop: with the run's own config every stream comes back bit for bit;
    /// with another config (or code) DIR/replay.json says which fields differ, by how much and
    /// from which tick, and DIR/replay.rrd shows the recorded and replayed curves side by side.
    ///
    /// Example: `quadvtc replay runs/X --out /tmp/kp2 --config kp2.toml` with kp2.toml holding
    /// `[estimator]` `kp = 2.0`.
    Replay {
        /// The recorded run's directory (its record/, config.toml, summary.json, params.log)
        run_dir: PathBuf,
        /// Where to write the replay (record/, replay.json, replay.rrd, config.toml)
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// A config file over the run's own; it may hold only what it changes
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// The first node replayed: estimator (from the recorded Sensors), planner (from the
        /// recorded Estimates) or controller (from the recorded Set-points)
        #[arg(long, default_value = "estimator")]
        from: quadvtc_shared::run::replay::ReplayFrom,
        /// The control law [default: the run's, from its summary.json]
        #[arg(long, value_parser = quadvtc_ipc::args::law_parser())]
        controller: Option<quadvtc_shared::nodes::ControllerKind>,
    },
    /// Read and change a running stack's live parameters (the newest run, or --run ID): posture
    /// gains, VTC/OLC gains, estimator gains, step length and height, by their config-file keys
    /// and units. A change is checked by the config file's rules and takes effect at the node's
    /// next tick; each is a line of RUN_DIR/params.log and an event in the viewer.
    ///
    /// Examples: `quadvtc param list`, `quadvtc param get control.posture.kp`,
    /// `quadvtc param set control.posture.kp 7.5`, `quadvtc param set control.vtc.kp "[20, 25, 25]"`.
    Param {
        #[command(subcommand)]
        action: ParamAction,
        /// The run [default: the newest running one]
        #[arg(long, value_name = "ID", global = true)]
        run: Option<String>,
    },
    /// Print the model derived from a URDF: legs, leg frames, lengths (mm), joint signs and limits (deg), masses.
    Robot {
        #[command(flatten)]
        robot: RobotArgs,
    },
    /// Write the configuration derived from a URDF, commented, for you to edit: stance height,
    /// step, period and gains scaled from the robot's legs and mass, the rest the defaults.
    /// `quadvtc run --config FILE` with it unchanged runs exactly what `--urdf PATH` runs.
    Init {
        /// The robot
        #[arg(long, value_name = "PATH")]
        urdf: PathBuf,
        /// Where to write the config (refused if it exists)
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        #[command(flatten)]
        packages: PackagePath,
        /// Write what `quadvtc tune` finds instead of the derivation (the same file as its tune.toml)
        #[arg(long)]
        tune: bool,
        #[command(flatten)]
        search: crate::tune_cmd::TuneArgs,
    },
    /// Search the robot-dependent settings (stance time, step height, stance height, kp, kd,
    /// stance load) for a trot within the bounds of docs/robots.md that meets the most
    /// robustness targets, then for the widest margin.
    ///
    /// Each candidate is a 10-s VTC trot of the in-process stack on flat ground (per sensor seed;
    /// it scores its worst), then each robustness axis once at its target as `quadvtc robustness
    /// --targets` runs it (`--flat`: none). The runs go on `--jobs` threads; the search is
    /// coordinate-wise from the derivation (docs/robots.md, "quadvtc tune") and does not depend
    /// on `--jobs`. Prints the table of what it tried; writes DIR/tune.toml (a commented config:
    /// `quadvtc run --config DIR/tune.toml`), tune.md, tune.json.
    Tune {
        /// The robot [default: the shipped URDF]
        #[arg(long, value_name = "PATH")]
        urdf: Option<PathBuf>,
        #[command(flatten)]
        packages: PackagePath,
        /// Physics engine: rapier or mujoco [default: rapier]
        #[arg(long, value_name = "NAME")]
        engine: Option<quadvtc_shared::config::Engine>,
        #[command(flatten)]
        search: crate::tune_cmd::TuneArgs,
        /// Output directory
        #[arg(long, default_value = "runs/tune", value_name = "DIR")]
        out: PathBuf,
    },
}

#[derive(Subcommand)]
pub(crate) enum ParamAction {
    /// Every live key with its value and the node that owns it
    List,
    /// One key's value
    Get { key: String },
    /// Set a key (a number, or an array "[a, b, c]"; one number sets every element)
    Set { key: String, value: String },
}

#[derive(Subcommand)]
pub(crate) enum BridgeAction {
    /// Make a CA, the bridge's certificate and config, and each peer's identity, every file
    /// owner-only: DIR/bridge/ goes to the robot, DIR/<peer>/ to that peer, DIR/ca.key stays
    /// off the robot (docs/security.md).
    ///
    /// Example: `quadvtc bridge keys --out keys --peer laptop --peer dashboard:read --host robot.local`.
    Keys {
        /// A new (or empty) directory
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// A peer: NAME (read and steer), NAME:read or NAME:steer; more than once for several
        #[arg(long, value_name = "NAME[:RIGHTS]", required = true)]
        peer: Vec<String>,
        /// A name or address peers reach the bridge by (beside localhost and 127.0.0.1); more
        /// than once for several
        #[arg(long, value_name = "HOST")]
        host: Vec<String>,
        /// How peers prove who they are
        #[arg(long, value_enum, default_value = "mtls")]
        auth: quadvtc_bridge::keys::Auth,
        /// Days the certificates are valid
        #[arg(long, default_value_t = 365)]
        days: u32,
    },
}

#[derive(Subcommand)]
pub(crate) enum RemoteAction {
    /// Print a topic's samples, one JSON object a line: estimate, setpoint, telemetry or truth
    Echo {
        topic: String,
        /// Stop after this many [default: until the stack ends]
        #[arg(long)]
        count: Option<u64>,
    },
    /// Send a velocity command (as `quadvtc send`)
    Send {
        #[command(flatten)]
        command: CommandArgs,
    },
}

/// A velocity command from the command line.
#[derive(clap::Args, Debug, Clone)]
pub(crate) struct CommandArgs {
    /// Forward speed, m/s (heading frame)
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub(crate) vx_mps: f64,
    /// Sideways speed, m/s, + left
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub(crate) vy_mps: f64,
    /// Yaw rate, deg/s, + counter-clockwise seen from above
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub(crate) yaw_rate_dps: f64,
    /// Stand (no velocity)
    #[arg(long, conflicts_with_all = ["vx_mps", "vy_mps", "yaw_rate_dps"])]
    pub(crate) stand: bool,
    /// Keep sending it this long, s (0: once)
    #[arg(long, default_value_t = 0.0)]
    pub(crate) for_s: f64,
    /// How often to send it meanwhile, Hz
    #[arg(long, default_value_t = 10.0)]
    pub(crate) rate_hz: f64,
}

impl CommandArgs {
    pub(crate) fn request(&self) -> quadvtc_shared::control::command::Request {
        let velocity = quadvtc_shared::control::command::BodyVelocity {
            vx: self.vx_mps,
            vy: self.vy_mps,
            yaw_rate: self.yaw_rate_dps.to_radians(),
        };
        if self.stand {
            quadvtc_shared::control::command::Request::Stand
        } else {
            quadvtc_shared::control::command::Request::Walk(velocity)
        }
    }
}

/// Whose robot a run walks: the launch file's config, or one derived from a URDF.
#[derive(clap::Args, Debug, Clone)]
pub(crate) struct RobotChoice {
    /// Your robot: every robot-dependent setting derived from this URDF (see `quadvtc init`)
    /// instead of the launch file's config
    #[arg(long, value_name = "PATH")]
    pub(crate) urdf: Option<PathBuf>,
    /// A config file over the derived one; it may hold only what it changes
    #[arg(long, value_name = "FILE")]
    pub(crate) config: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) packages: PackagePath,
    /// Physics engine: rapier or mujoco (a build with MuJoCo: scripts/install-mujoco.sh)
    /// [default: the config's physics.engine, rapier]
    #[arg(long, value_name = "NAME")]
    pub(crate) engine: Option<quadvtc_shared::config::Engine>,
}

impl RobotChoice {
    /// A run request for `launch` (default `launch/trot.toml`) with this robot.
    pub(crate) fn request(self, launch: Option<PathBuf>) -> run::RunRequest {
        let launch = launch.unwrap_or_else(|| default_asset("launch/trot.toml"));
        run::RunRequest {
            urdf: self.urdf,
            config: self.config,
            package_paths: self.packages.dirs,
            engine: self.engine,
            ..run::RunRequest::new(&launch)
        }
    }
}

pub(crate) fn parse_leg(text: &str) -> Result<LegId, String> {
    LegId::parse(text).ok_or_else(|| format!("unknown leg '{text}'; expected lf, rf, lh or rh"))
}

/// An asset by its repository path: from the working directory if it is there (a checkout),
/// otherwise from the source tree this binary was built from.
pub(crate) fn default_asset(relative: &str) -> PathBuf {
    let local = PathBuf::from(relative);
    if local.exists() {
        return local;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(relative)
}

pub(crate) fn load_robot(path: Option<&Path>, packages: &PackagePath) -> Result<RobotModel> {
    let path = path.map(Path::to_path_buf).unwrap_or_else(|| default_asset("assets/quadvtc.urdf"));
    check_package_paths(&packages.dirs)?;
    let robot = RobotModel::from_urdf_file_with_packages(&path, &packages.dirs)?;
    for warning in &robot.warnings {
        eprintln!("warning: {warning}");
    }
    Ok(robot)
}

/// A `--package-path` that is not a folder: named before anything is loaded.
pub(crate) fn check_package_paths(dirs: &[PathBuf]) -> Result<()> {
    match dirs.iter().find(|d| !d.is_dir()) {
        Some(d) => anyhow::bail!("--package-path {}: not a folder", d.display()),
        None => Ok(()),
    }
}
