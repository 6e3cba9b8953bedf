//! quadvtc-planner: the planner alone in its process, as the four-process stack runs it (see
//! [`quadvtc_control`]).

use quadvtc_shared::run::options::Role;

fn main() {
    quadvtc_ipc::service::run_nodes(
        "quadvtc-planner",
        &[Role::Planner],
        "quadvtc's planner process (started by `quadvtc run`)",
        quadvtc_control::host,
    );
}
