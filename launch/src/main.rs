//! `quadvtc`: the command line of the quadvtc stack.
//!
//! Paper units at this edge: millimetres and degrees in, millimetres and degrees out. Inside, SI.

mod bench;
mod bench_against;
mod bench_record;
mod in_process;
mod ipc_bench;
mod launch_file;
mod plot;
mod report;
mod robot_cmd;
mod run;
mod sim_clock;
mod soak;
mod remote;
mod param_cmd;
mod replay_cmd;
mod steer;
mod summary;
mod timer_floor;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use nalgebra::Vector3;
use quadvtc_shared::config::Config;
use quadvtc_shared::kinematics::{foot_position_in_leg_frame, inverse_kinematics_in_leg_frame, JointAngles};
use quadvtc_shared::posture::NominalStance;
use quadvtc_shared::robot::{LegId, LegModel, RobotModel};
use quadvtc_shared::workspace::{gait_feasibility, planned_foot_in_body, sample_workspace, BoundingBox};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "quadvtc", version, about = "Quadruped trot with virtual torque control: leg kinematics, workspace and the control stack")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Which frame positions are given in.
#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum Frame {
    /// The paper's leg base frame {0}: origin on the side-swing axis, x0 along the straight leg
    /// (down), y0 outward along the hip axis, z0 along the side-swing axis.
    Leg,
    /// The frame of the URDF's root link (body): x forward, y left, z up.
    Body,
}

/// Which convention joint angles are given in.
#[derive(Clone, Copy, ValueEnum, PartialEq)]
enum Angles {
    /// The paper's θ1 (side swing, + outward), θ2 (hip, + foot backward), θ3 (knee, ≤ 0 bent).
    Paper,
    /// The URDF's joint angles (about each joint's own axis); equal to the paper's for the shipped robot.
    Urdf,
}

#[derive(clap::Args)]
struct RobotArgs {
    /// The robot's URDF [default: assets/quadvtc.urdf]
    #[arg(long, value_name = "PATH")]
    urdf: Option<PathBuf>,
    #[command(flatten)]
    packages: PackagePath,
}

/// Where `package://NAME/…` meshes are.
#[derive(clap::Args, Debug, Clone, Default)]
struct PackagePath {
    /// A folder holding ROS packages (or one package's folder) for the URDF's `package://` meshes,
    /// searched before ROS_PACKAGE_PATH; may be given more than once
    #[arg(long = "package-path", value_name = "DIR")]
    dirs: Vec<PathBuf>,
}

#[derive(clap::Args)]
struct LegArgs {
    /// Which leg: lf, rf, lh or rh
    #[arg(long, default_value = "lf", value_parser = parse_leg)]
    leg: LegId,
    /// Frame of the foot position
    #[arg(long, value_enum, default_value_t = Frame::Leg)]
    frame: Frame,
    /// Convention of the joint angles
    #[arg(long, value_enum, default_value_t = Angles::Paper)]
    angles: Angles,
    /// Print one JSON object instead of text
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum Command {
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
        /// Controller: vtc or olc [default: the launch file's]
        #[arg(long)]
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
        viewer: Option<quadvtc_shared::options::ViewerMode>,
        /// Step the same nodes in this one process instead (lockstep, no viewer): the same
        /// truth.csv, byte for byte; the baseline of the benchmarks
        #[arg(long, conflicts_with = "compare")]
        in_process: bool,
        /// Add the network bridge (zenoh), listening on ENDPOINT: the estimate, set-points,
        /// telemetry and truth out, velocity commands in (`quadvtc remote`). tcp/127.0.0.1:PORT
        /// serves this host only; for other hosts tls/0.0.0.0:PORT with --bridge-config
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
    /// in one, the whole tick, the physics step, the viewer's cost, the real-time stack, the network bridge's cost and round trip.
    ///
    /// Every case is repeated (--repeats) and shown as min / median / max with the placement it
    /// ran on; comparisons are ratios within the run. Prints a table and writes DIR/bench.json
    /// (with the machine: CPUs, model, kernel). With --against an earlier bench.json it also says
    /// which figures held on this second run.
    Bench {
        /// Which: ipc, single, viewer, record, realtime, bridge or all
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
        viewer: quadvtc_shared::options::ViewerMode,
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
        /// e.g. tls/192.168.1.20:7447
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
        /// The bridge's endpoint, e.g. tls/192.168.1.20:7447 or tcp/127.0.0.1:7447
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
        from: quadvtc_shared::replay::ReplayFrom,
        /// Controller [default: the run's, from its summary.json]
        #[arg(long)]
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
    },
}

#[derive(Subcommand)]
enum ParamAction {
    /// Every live key with its value and the node that owns it
    List,
    /// One key's value
    Get { key: String },
    /// Set a key (a number, or an array "[a, b, c]"; one number sets every element)
    Set { key: String, value: String },
}

#[derive(Subcommand)]
enum BridgeAction {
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
enum RemoteAction {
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
struct CommandArgs {
    /// Forward speed, m/s (heading frame)
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    vx_mps: f64,
    /// Sideways speed, m/s, + left
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    vy_mps: f64,
    /// Yaw rate, deg/s, + counter-clockwise seen from above
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    yaw_rate_dps: f64,
    /// Stand (no velocity)
    #[arg(long, conflicts_with_all = ["vx_mps", "vy_mps", "yaw_rate_dps"])]
    stand: bool,
    /// Keep sending it this long, s (0: once)
    #[arg(long, default_value_t = 0.0)]
    for_s: f64,
    /// How often to send it meanwhile, Hz
    #[arg(long, default_value_t = 10.0)]
    rate_hz: f64,
}

impl CommandArgs {
    fn request(&self) -> quadvtc_shared::command::Request {
        let velocity = quadvtc_shared::command::BodyVelocity { vx: self.vx_mps, vy: self.vy_mps, yaw_rate: self.yaw_rate_dps.to_radians() };
        if self.stand { quadvtc_shared::command::Request::Stand } else { quadvtc_shared::command::Request::Walk(velocity) }
    }
}

/// Whose robot a run walks: the launch file's config, or one derived from a URDF.
#[derive(clap::Args, Debug, Clone)]
struct RobotChoice {
    /// Your robot: every robot-dependent setting derived from this URDF (see `quadvtc init`)
    /// instead of the launch file's config
    #[arg(long, value_name = "PATH")]
    urdf: Option<PathBuf>,
    /// A config file over the derived one; it may hold only what it changes
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    #[command(flatten)]
    packages: PackagePath,
}

impl RobotChoice {
    /// A run request for `launch` (default `launch/trot.toml`) with this robot.
    fn request(self, launch: Option<PathBuf>) -> run::RunRequest {
        let launch = launch.unwrap_or_else(|| default_asset("launch/trot.toml"));
        run::RunRequest { urdf: self.urdf, config: self.config, package_paths: self.packages.dirs, ..run::RunRequest::new(&launch) }
    }
}

fn parse_leg(text: &str) -> Result<LegId, String> {
    LegId::parse(text).ok_or_else(|| format!("unknown leg '{text}'; expected lf, rf, lh or rh"))
}

/// An asset by its repository path: from the working directory if it is there (a checkout),
/// otherwise from the source tree this binary was built from.
fn default_asset(relative: &str) -> PathBuf {
    let local = PathBuf::from(relative);
    if local.exists() {
        return local;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(relative)
}

fn load_robot(path: Option<&Path>, packages: &PackagePath) -> Result<RobotModel> {
    let path = path.map(Path::to_path_buf).unwrap_or_else(|| default_asset("assets/quadvtc.urdf"));
    check_package_paths(&packages.dirs)?;
    let robot = RobotModel::from_urdf_file_with_packages(&path, &packages.dirs)?;
    for warning in &robot.warnings {
        eprintln!("warning: {warning}");
    }
    Ok(robot)
}

/// A `--package-path` that is not a folder: named before anything is loaded.
fn check_package_paths(dirs: &[PathBuf]) -> Result<()> {
    match dirs.iter().find(|d| !d.is_dir()) {
        Some(d) => anyhow::bail!("--package-path {}: not a folder", d.display()),
        None => Ok(()),
    }
}

/// An error the user caused with a reachable-or-not question: exit code 2, one line.
struct Unreachable(String);

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if let Some(Unreachable(reason)) = e.downcast_ref::<Unreachable>() {
                eprintln!("unreachable: {reason}");
                return ExitCode::from(2);
            }
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

impl std::fmt::Debug for Unreachable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::fmt::Display for Unreachable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Unreachable {}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Fk { deg, leg, robot } => fk(&deg, &leg, &robot),
        Command::Ik { mm, leg, robot } => ik(&mm, &leg, &robot),
        Command::Workspace { samples, seed, out, leg, config, urdf, packages } => workspace(samples, seed, &out, leg, config, urdf, &packages),
        Command::Send { run, command } => steer::send(run.as_deref(), command.request(), command.for_s, command.rate_hz),
        Command::Teleop { run, connect: None, .. } => steer::teleop_local(run.as_deref()),
        Command::Teleop { run, connect: Some(endpoint), identity } => {
            let mut link = remote::RemoteLink::connect(&endpoint, run.as_deref(), &remote::identity(identity.as_deref())?)?;
            steer::teleop(&mut link, steer::DEFAULT_INCREMENTS)
        }
        Command::Remote { connect, run, identity, action: RemoteAction::Echo { topic, count } } => remote::echo(&connect, run.as_deref(), &remote::identity(identity.as_deref())?, &topic, count),
        Command::Remote { connect, run, identity, action: RemoteAction::Send { command } } => {
            remote::send(&connect, run.as_deref(), &remote::identity(identity.as_deref())?, command.request(), command.for_s, command.rate_hz)
        }
        Command::Bridge { action: BridgeAction::Keys { out, peer, host, auth, days } } => {
            let peers = peer.iter().map(|p| quadvtc_bridge::keys::parse_peer(p)).collect::<Result<Vec<_>>>()?;
            let made = quadvtc_bridge::keys::make_keys(&quadvtc_bridge::keys::KeysRequest { out: out.clone(), peers, hosts: host, auth, days })?;
            println!("wrote {}: the CA (keep {} off the robot)", out.display(), out.join("ca.key").display());
            println!("  {}  -> the robot: quadvtc run --clock realtime --bridge tls/0.0.0.0:7447 --bridge-config {}", made.bridge_dir.display(), made.bridge_dir.join("bridge.toml").display());
            for dir in &made.peer_dirs {
                println!("  {}  -> that peer: quadvtc remote --connect tls/ROBOT:7447 --identity {} echo estimate", dir.display(), dir.display());
            }
            Ok(())
        }
        Command::Replay { run_dir, out, config, from, controller } => {
            let summary = replay_cmd::replay(&replay_cmd::ReplayRequest { run_dir, out: out.clone(), config, from, controller })?;
            println!("{}", summary["summary"].as_str().unwrap_or_default());
            println!("wrote {} (replay.json, replay.rrd, record/)", out.display());
            Ok(())
        }
        Command::Param { action, run } => match action {
            ParamAction::List => param_cmd::list(run.as_deref()),
            ParamAction::Get { key } => param_cmd::get(run.as_deref(), &key),
            ParamAction::Set { key, value } => param_cmd::set(run.as_deref(), &key, &value),
        },
        Command::Robot { robot } => robot_cmd::describe(&load_robot(robot.urdf.as_deref(), &robot.packages)?),
        Command::Report { out, launch, robot } => report::report(&out, &robot.request(launch)),
        Command::Bench { only, realtime_duration, repeats, duration, hop_rounds, out, launch, against, robot } => {
            let against = against.as_deref().map(bench_against::Earlier::read).transpose()?;
            let plan = bench::BenchPlan { which: only, repeats, duration, realtime_duration, hop_rounds, against };
            bench::bench(&robot.request(launch), &out, &plan)
        }
        Command::Soak { minutes, out, viewer, launch, hog, robot } => {
            if soak::soak(&robot.request(launch), minutes, &out, &viewer, hog)? {
                Ok(())
            } else {
                anyhow::bail!("the soak failed a criterion; see {}", out.join("soak.md").display())
            }
        }
        Command::IpcPeer { transport, size, count, run_id, socket, cpu } => {
            let socket = if socket.is_empty() { ipc_bench::default_socket().display().to_string() } else { socket };
            ipc_bench::peer(&transport, size, count, &run_id, &socket, cpu)
        }
        Command::Init { urdf, out, packages } => {
            check_package_paths(&packages.dirs)?;
            robot_cmd::init(&urdf, &out, &packages.dirs)
        }
        Command::Run { launch, controller, robot, clock, duration, out, compare, viewer, in_process, bridge, bridge_config, insecure, no_record } => {
            let record = no_record.then_some(false);
            let request = run::RunRequest { controller, clock, duration, out, viewer, bridge, bridge_config, insecure, record, ..robot.request(launch) };
            run::check_bridge(&request)?;
            if in_process {
                let result = in_process::run_in_process(&request)?;
                print_summary(&result.summary);
                eprintln!("quadvtc run: wrote {}", result.dir.join("summary.json").display());
                return Ok(());
            }
            run_stack(&request, compare)
        }
    }
}

fn finite3(values: &[f64], what: &str) -> Result<Vector3<f64>> {
    let v = Vector3::new(values[0], values[1], values[2]);
    if let Some(bad) = v.iter().find(|c| !c.is_finite()) {
        anyhow::bail!("{what} must be finite numbers, got {bad}");
    }
    Ok(v)
}

fn paper_angles(leg: &LegModel, q: JointAngles, angles: Angles) -> JointAngles {
    match angles {
        Angles::Paper => q,
        Angles::Urdf => leg.paper_from_urdf(&q),
    }
}

fn fk(deg: &[f64], args: &LegArgs, robot: &RobotArgs) -> Result<()> {
    let robot = load_robot(robot.urdf.as_deref(), &robot.packages)?;
    let leg = robot.leg(args.leg);
    let q = paper_angles(leg, finite3(deg, "--deg")?.map(f64::to_radians), args.angles);
    let p_leg = foot_position_in_leg_frame(&leg.lengths, &q);
    let p = match args.frame {
        Frame::Leg => p_leg,
        Frame::Body => leg.frame.point_to_body(&p_leg),
    } * 1e3;
    if args.json {
        println!("{}", serde_json::json!({ "foot_mm": [p.x, p.y, p.z] }));
    } else {
        println!(
            "foot of leg {} in the {} frame: ({:.4}, {:.4}, {:.4}) mm",
            args.leg,
            frame_name(args.frame),
            p.x,
            p.y,
            p.z
        );
    }
    Ok(())
}

fn frame_name(frame: Frame) -> &'static str {
    match frame {
        Frame::Leg => "leg {0}",
        Frame::Body => "body",
    }
}

fn ik(mm: &[f64], args: &LegArgs, robot: &RobotArgs) -> Result<()> {
    let robot = load_robot(robot.urdf.as_deref(), &robot.packages)?;
    let leg = robot.leg(args.leg);
    let target = finite3(mm, "--mm")? * 1e-3;
    let target_leg = match args.frame {
        Frame::Leg => target,
        Frame::Body => leg.frame.point_to_leg(&target),
    };
    let q = inverse_kinematics_in_leg_frame(&leg.lengths, &leg.limits, &target_leg)
        .map_err(|e| anyhow::Error::new(Unreachable(format!("leg {}: {e}", args.leg))))?;
    let q = match args.angles {
        Angles::Paper => q,
        Angles::Urdf => leg.urdf_from_paper(&q),
    }
    .map(f64::to_degrees);
    if args.json {
        println!("{}", serde_json::json!({ "joints_deg": [q.x, q.y, q.z] }));
    } else {
        println!("joints of leg {}: side swing {:.4} deg, hip {:.4} deg, knee {:.4} deg", args.leg, q.x, q.y, q.z);
    }
    Ok(())
}

fn workspace(
    samples: Option<usize>,
    seed: Option<u64>,
    out: &Path,
    leg_id: LegId,
    config: Option<PathBuf>,
    urdf: Option<PathBuf>,
    packages: &PackagePath,
) -> Result<()> {
    let config_path = config.unwrap_or_else(|| default_asset("assets/quadvtc.toml"));
    let config = Config::load(&config_path)?;
    let mut packages = packages.clone();
    packages.dirs.extend(config.package_paths.iter().cloned());
    let robot = load_robot(Some(urdf.as_deref().unwrap_or(&config.urdf)), &packages)?;
    let samples = samples.unwrap_or(config.workspace.samples);
    if samples == 0 {
        anyhow::bail!("--samples must be at least 1");
    }
    let seed = seed.unwrap_or(config.workspace.seed);
    let leg = robot.leg(leg_id);

    let points = sample_workspace(&leg.lengths, &leg.limits, samples, seed);
    std::fs::create_dir_all(out).with_context(|| format!("cannot create the output directory {}", out.display()))?;
    let csv_path = out.join("workspace.csv");
    write_workspace_csv(&csv_path, &points, leg, seed)?;

    // The configured gait's foot path, in the same leg frame, drawn over the cloud.
    let stance = NominalStance::below_hips(&robot, config.body_height);
    let trot = config.gait_schedule();
    let path: Vec<Vector3<f64>> = (0..200)
        .map(|k| {
            let t = config.gait.period * k as f64 / 200.0 - trot.phase_offset(leg_id) * config.gait.period;
            leg.frame.point_to_leg(&planned_foot_in_body(&stance, &trot, leg_id, t))
        })
        .collect();
    let png_path = out.join("workspace.png");
    plot::workspace_figure(&png_path, &points, &path, leg_id)?;

    let bounds = BoundingBox::of(&points).expect("at least one sample");
    println!("workspace of leg {leg_id}: {samples} samples, seed {seed}, leg frame {{0}}");
    for (axis, k) in [("x0", 0), ("y0", 1), ("z0", 2)] {
        println!("  {axis}: [{:9.4}, {:9.4}] mm", bounds.min[k] * 1e3, bounds.max[k] * 1e3);
    }
    let gait = config.gait;
    print!(
        "gait S = {:.1} mm, H = {:.1} mm, T = {} s, duty {}: ",
        gait.step_length * 1e3,
        gait.step_height * 1e3,
        gait.period,
        gait.duty
    );
    match gait_feasibility(&robot, &stance, &trot, config.workspace.feasibility_samples) {
        Ok(m) => println!(
            "feasible on all legs; smallest joint-limit margin {:.3} deg ({} joint of leg {} at {:.3} s into its cycle)",
            m.margin.to_degrees(),
            m.joint,
            m.leg,
            m.cycle_time
        ),
        Err(e) => println!("INFEASIBLE: {e}"),
    }
    println!("wrote {} and {}", csv_path.display(), png_path.display());
    Ok(())
}

fn write_workspace_csv(path: &Path, points: &[Vector3<f64>], leg: &LegModel, seed: u64) -> Result<()> {
    let file = std::fs::File::create(path).with_context(|| format!("cannot write {}", path.display()))?;
    let mut w = std::io::BufWriter::new(file);
    // Regenerate the angles with the same seed so each row carries its joint configuration.
    let mut rng = quadvtc_shared::rng::SplitMix64::new(seed);
    writeln!(w, "side_swing_deg,hip_deg,knee_deg,x_mm,y_mm,z_mm")?;
    for p in points {
        let q = JointAngles::from_fn(|i, _| rng.uniform(leg.limits.lower[i], leg.limits.upper[i]));
        debug_assert!((foot_position_in_leg_frame(&leg.lengths, &q) - p).norm() < 1e-12);
        let (d, m) = (q.map(f64::to_degrees), p * 1e3);
        writeln!(w, "{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}", d.x, d.y, d.z, m.x, m.y, m.z)?;
    }
    w.flush()?;
    Ok(())
}

fn print_summary(summary: &serde_json::Value) {
    println!("{}", serde_json::to_string_pretty(summary).unwrap_or_default());
}

fn run_stack(request: &run::RunRequest, compare: bool) -> Result<()> {
    if !compare {
        let result = run::run_once(request, None, None, None)?;
        print_summary(&result.summary);
        eprintln!("quadvtc run: wrote {}", result.dir.join("summary.json").display());
        if !result.failures.is_empty() {
            anyhow::bail!("the run failed: {}", result.failures.join("; "));
        }
        return Ok(());
    }
    let dir = request.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(format!("compare-{}", std::process::id())));
    let mut summaries = Vec::new();
    let recording_id = format!("quadvtc-compare-{}", std::process::id());
    for kind in [quadvtc_ipc::ControllerKind::Vtc, quadvtc_ipc::ControllerKind::Olc] {
        let join = run::ViewerJoin { recording_id: recording_id.clone(), prefix: kind.to_string() };
        let result = run::run_once(request, Some(kind), Some(dir.join(kind.to_string())), Some(&join))?;
        if !result.failures.is_empty() {
            anyhow::bail!("the {kind} run failed: {}", result.failures.join("; "));
        }
        summaries.push(result.summary);
    }
    let ratio = |key: &str| {
        let (v, o) = (summaries[0][key].as_f64().unwrap_or(f64::NAN), summaries[1][key].as_f64().unwrap_or(f64::NAN));
        serde_json::json!(v.abs() / o.abs())
    };
    let comparison = serde_json::json!({
        "vtc": summaries[0],
        "olc": summaries[1],
        "vtc_over_olc": {
            "pitch_p2p": ratio("pitch_p2p_deg"),
            "roll_p2p": ratio("roll_p2p_deg"),
            "yaw_drift_abs": ratio("yaw_drift_deg"),
        },
    });
    std::fs::write(dir.join("comparison.json"), serde_json::to_string_pretty(&comparison)? + "\n")?;
    // One recording with both runs (same recording id, entity prefixes vtc/ and olc/). Byte
    // concatenation breaks the files' footers; rerun's own `rrd merge` writes a valid one.
    let (vtc_rrd, olc_rrd) = (dir.join("vtc/run.rrd"), dir.join("olc/run.rrd"));
    if vtc_rrd.exists() && olc_rrd.exists() {
        let scratch = std::env::temp_dir().join("quadvtc-rerun-cli");
        let merged = std::process::Command::new("rerun")
            .args(["rrd", "merge"])
            .args(recording_segments(&vtc_rrd))
            .args(recording_segments(&olc_rrd))
            .arg("-o")
            .arg(dir.join("compare.rrd"))
            .env("CI", "1")
            .env("XDG_CONFIG_HOME", &scratch)
            .env("XDG_DATA_HOME", &scratch)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .status();
        match merged {
            Ok(status) if status.success() => eprintln!("quadvtc run: wrote {} (VTC beside OLC)", dir.join("compare.rrd").display()),
            _ => eprintln!(
                "quadvtc run: no compare.rrd (needs the rerun CLI: scripts/install-rerun-cli.sh); open both runs together with: rerun {} {}",
                dir.join("vtc/run*.rrd").display(),
                dir.join("olc/run*.rrd").display()
            ),
        }
    }
    print_summary(&comparison);
    eprintln!("quadvtc run: wrote {}", dir.join("comparison.json").display());
    Ok(())
}

/// A recording and the segments the viewer wrote after it (`run.rrd`, `run-2.rrd`, ...), in order.
fn recording_segments(first: &std::path::Path) -> Vec<PathBuf> {
    let mut files = vec![first.to_path_buf()];
    for k in 2.. {
        let next = quadvtc_ipc::recording_file(first, k);
        if !next.exists() {
            break;
        }
        files.push(next);
    }
    files
}

