//! quadvtc-control: the control nodes a launch file groups into one process (`--nodes
//! estimator,planner,controller`), hand-offs between them by calls (see [`quadvtc_control`]).

use quadvtc_shared::run::options::Role;

fn main() {
    quadvtc_ipc::service::run_nodes(
        "quadvtc-control",
        &[Role::Estimator, Role::Planner, Role::Controller],
        "quadvtc's control process: the estimator, planner and controller the launch file groups into it (started by `quadvtc run`)",
        quadvtc_control::host,
    );
}
