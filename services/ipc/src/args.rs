//! The command line every service takes from the launcher.

use crate::faults;
use anyhow::Result;
use clap::builder::TypedValueParser as _;
use quadvtc_shared::run::graph::Grouping;
use quadvtc_shared::run::options::{Clock, ControllerKind, Handoff, Role};
use std::path::PathBuf;

/// The command line every service takes from the launcher.
#[derive(Debug, Clone, clap::Args)]
pub struct ServiceArgs {
    /// Run configuration (assets/quadvtc.toml)
    #[arg(long)]
    pub config: PathBuf,
    /// Run identifier: isolates this run's iceoryx2 resources from every other run
    #[arg(long)]
    pub run_id: String,
    /// Directory for this service's outputs (CSV, stats)
    #[arg(long)]
    pub run_dir: PathBuf,
    /// lockstep or realtime
    #[arg(long, default_value_t = Clock::Lockstep)]
    pub clock: Clock,
    /// How a lockstep chain hands a tick on: doorbell or waitset
    #[arg(long, default_value_t = Handoff::Doorbell)]
    pub handoff: Handoff,
    /// The control law
    #[arg(long, default_value_t = ControllerKind::VTC, value_parser = law_parser())]
    pub controller: ControllerKind,
    /// Run length, s [default: the config's gait.duration_s]
    #[arg(long)]
    pub duration: Option<f64>,
    /// How long a service waits for a missing peer before giving up, s
    #[arg(long, default_value_t = 10.0)]
    pub peer_timeout: f64,
    /// Processes beside the control loop that read Truth (viewer, bridge): physics waits for
    /// them to subscribe to it before tick 0
    #[arg(long, default_value_t = 0)]
    pub expect_viewers: usize,
    /// Faults to inject (JSON written by the launcher from the launch file's [[fault]] tables)
    #[arg(long)]
    pub faults: Option<PathBuf>,
    /// Scripted velocity commands (JSON written by the launcher from the launch file's
    /// [[command]] tables)
    #[arg(long)]
    pub commands: Option<PathBuf>,
    /// This process replaces one that died (`restart = "on-failure"`): append to the run's
    /// files rather than start them afresh
    #[arg(long)]
    pub restarted: bool,
    /// Scripted parameter changes (JSON written by the launcher from the launch file's [[param]]
    /// tables)
    #[arg(long)]
    pub params: Option<PathBuf>,
    /// Record what this process publishes on the control path into RUN_DIR/record/
    #[arg(long)]
    pub record: bool,
    /// The nodes this process runs, in the loop's order, e.g. estimator,planner,controller
    /// [default: the binary's own]
    #[arg(long, value_delimiter = ',')]
    pub nodes: Vec<Role>,
    /// How the run groups the loop's nodes into processes (processes split by |, nodes by ,):
    /// which hand-offs are calls and which are iceoryx2 topics
    #[arg(long, default_value_t = Grouping::default())]
    pub grouping: Grouping,
}

impl ServiceArgs {
    /// The nodes this process runs (`--nodes`, else `default`), checked to be one process of
    /// the grouping.
    /// Whether this process hands the lockstep chain's ticks on by doorbells.
    pub fn rings_doorbells(&self) -> bool {
        self.clock == Clock::Lockstep && self.handoff == Handoff::Doorbell
    }

    pub fn hosted_nodes(&self, default: &[Role]) -> Result<Vec<Role>> {
        let nodes = if self.nodes.is_empty() { default.to_vec() } else { self.nodes.clone() };
        let Some(&first) = nodes.first() else { anyhow::bail!("--nodes: no nodes") };
        if self.grouping.group_of(first) != nodes.as_slice() {
            let list: Vec<&str> = nodes.iter().map(|r| r.name()).collect();
            anyhow::bail!("--nodes {}: not one process of --grouping {}", list.join(","), self.grouping);
        }
        Ok(nodes)
    }

    /// The scripted velocity commands, checked (none without `--commands`).
    pub fn script(&self) -> Result<Vec<quadvtc_shared::control::command::ScriptedCommand>> {
        let Some(path) = &self.commands else { return Ok(Vec::new()) };
        let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
        let entries: Vec<quadvtc_shared::control::command::ScriptedCommandFile> =
            serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        quadvtc_shared::control::command::check_script(&entries).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
    }

    /// The recorder of `T`'s stream in the run directory, if this run records (a restarted
    /// process carries on its predecessor's file).
    pub fn recorder<T: quadvtc_shared::data::record::Recorded>(
        &self,
        writer: &str,
    ) -> Result<Option<quadvtc_shared::data::record::Recorder<T>>> {
        if !self.record {
            return Ok(None);
        }
        Ok(Some(
            quadvtc_shared::data::record::Recorder::create(&self.run_dir, writer, self.restarted)
                .map_err(|e| anyhow::anyhow!("{e}"))?,
        ))
    }

    /// The scripted parameter changes (none without `--params`).
    pub fn param_script(&self) -> Result<Vec<quadvtc_shared::run::params::ScriptedParam>> {
        let Some(path) = &self.params else { return Ok(Vec::new()) };
        let text = std::fs::read_to_string(path).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
    }

    /// The faults addressed to `process`.
    pub fn faults_for(&self, process: &str) -> Result<faults::Faults> {
        faults::Faults::load(self.faults.as_deref(), process)
    }
}

/// `--controller`'s parser: the names of [`quadvtc_shared::control::laws::LAWS`], each with its line in
/// `--help`.
pub fn law_parser() -> impl clap::builder::TypedValueParser<Value = ControllerKind> {
    let laws =
        quadvtc_shared::control::laws::LAWS.iter().map(|l| clap::builder::PossibleValue::new(l.name).help(l.about));
    clap::builder::PossibleValuesParser::new(laws).map(|name| name.parse().expect("every listed law parses"))
}
