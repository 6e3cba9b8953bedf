//! Run tooling: the node graph and its groupings, the run's options, live parameters, settings
//! derived from a URDF, the figures of a run, replay, the chain profile and the rerun CLI.

pub mod chain_profile;
pub mod derived;
pub mod graph;
pub mod ground_figures;
pub mod metrics;
pub mod options;
pub mod params;
pub mod replay;
pub mod rerun_cli;
pub mod robustness;
pub mod rules;
pub mod targets;
pub mod tune;
