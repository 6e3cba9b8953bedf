//! What the user asked of a run on the command line, over its launch file: the request that
//! [`crate::launch_file::resolve`] turns into a run and [`crate::run`] carries out.

use quadvtc_shared::run::options::{Clock, ControllerKind, ViewerMode};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// What the user asked for on the command line (overrides the launch file).
#[derive(Debug, Clone)]
pub struct RunRequest {
    pub launch: PathBuf,
    pub controller: Option<ControllerKind>,
    pub clock: Option<Clock>,
    pub duration: Option<f64>,
    pub out: Option<PathBuf>,
    /// Viewer mode, overriding the launch file's.
    pub viewer: Option<ViewerMode>,
    /// Sample every process's resident memory this often into RUN_DIR/rss.csv (the soak).
    pub rss_every: Option<Duration>,
    /// A robot of the user's: the config derived from it (`quadvtc_shared::run::derived`) replaces
    /// the launch file's.
    pub urdf: Option<PathBuf>,
    /// A config file over the derived one (it may hold only what it changes).
    pub config: Option<PathBuf>,
    /// `--package-path`: folders for the URDF's `package://` meshes, before the config's.
    pub package_paths: Vec<PathBuf>,
    /// `--bridge ENDPOINT`: add the network bridge, listening there (replacing the launch
    /// file's bridge, if it has one).
    pub bridge: Option<String>,
    /// The bridge's `--rate-hz` [default: its own, 50].
    pub bridge_rate_hz: Option<f64>,
    /// `--bridge-config FILE`: the bridge's security (docs/security.md).
    pub bridge_config: Option<PathBuf>,
    /// `--insecure`: the bridge may listen beyond loopback without TLS and peer authentication.
    pub insecure: bool,
    /// Record the control path (overriding the launch file's `record`).
    pub record: Option<bool>,
    /// `--engine`: the physics engine, over the config's `physics.engine`.
    pub engine: Option<quadvtc_shared::config::Engine>,
    /// `--handoff`: how a lockstep chain hands each tick on [default: doorbell].
    pub handoff: Option<quadvtc_shared::run::options::Handoff>,
    /// The ground's torsional friction per unit of μ, m, over the config's (MuJoCo only): the
    /// bench's point-contact runs set 0.
    pub torsional_friction_per_mu_m: Option<f64>,
    /// The sensors' noise seed, over the config's `sensors.seed`: `quadvtc robustness --seeds`.
    pub sensor_seed: Option<u64>,
}

impl RunRequest {
    /// A request for `launch` with everything else from the launch file.
    pub fn new(launch: &Path) -> Self {
        RunRequest {
            launch: launch.to_path_buf(),
            controller: None,
            clock: None,
            duration: None,
            out: None,
            viewer: None,
            rss_every: None,
            urdf: None,
            config: None,
            package_paths: Vec::new(),
            bridge: None,
            bridge_rate_hz: None,
            bridge_config: None,
            insecure: false,
            record: None,
            engine: None,
            handoff: None,
            torsional_friction_per_mu_m: None,
            sensor_seed: None,
        }
    }
}

/// `YYYYmmdd-HHMMSS` in UTC.
pub fn timestamp() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}{month:02}{day:02}-{:02}{:02}{:02}", rem / 3600, rem % 3600 / 60, rem % 60)
}
