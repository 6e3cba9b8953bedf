//! quadvtc-controller: the controller alone in its process, as the four-process stack runs it (see
//! [`quadvtc_control`]).

use quadvtc_shared::run::options::Role;

fn main() {
    quadvtc_ipc::service::run_nodes(
        "quadvtc-controller",
        &[Role::Controller],
        "quadvtc's controller process (started by `quadvtc run`)",
        quadvtc_control::host,
    );
}
