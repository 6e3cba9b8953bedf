//! The stack's node graph, declared once: each node's inputs and outputs, the lockstep order,
//! and how a launch file groups the nodes into OS processes ([`Grouping`]).
//!
//! One tick runs physics → estimator → planner → controller → physics. Within a process a
//! hand-off is a direct call; between processes it is an iceoryx2 topic. Everything that needs
//! to know which is which — which process subscribes to what, who waits for whom at start-up —
//! asks the [`Grouping`], so a new grouping is a launch file, not code.

use crate::run::options::Role;
use std::fmt;
use std::str::FromStr;

/// A sample stream of the control loop (the iceoryx2 topic of the same name between processes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    Sensors,
    Truth,
    Estimate,
    Setpoint,
    Command,
    /// From outside the loop (`quadvtc teleop`, `send`, the bridge): no node publishes it.
    VelocityCommand,
}

/// One node: what it takes and what it gives.
#[derive(Debug, Clone, Copy)]
pub struct NodeSpec {
    pub role: Role,
    pub inputs: &'static [Topic],
    pub outputs: &'static [Topic],
}

/// The graph, in lockstep order (physics first: it is the clock).
pub const GRAPH: [NodeSpec; 4] = [
    NodeSpec { role: Role::Physics, inputs: &[Topic::Command], outputs: &[Topic::Sensors, Topic::Truth] },
    NodeSpec { role: Role::Estimator, inputs: &[Topic::Sensors], outputs: &[Topic::Estimate] },
    NodeSpec {
        role: Role::Planner,
        inputs: &[Topic::Estimate, Topic::Command, Topic::VelocityCommand],
        outputs: &[Topic::Setpoint],
    },
    NodeSpec { role: Role::Controller, inputs: &[Topic::Sensors, Topic::Setpoint], outputs: &[Topic::Command] },
];

/// The nodes of the graph, in lockstep order.
pub const NODES: [Role; 4] = [Role::Physics, Role::Estimator, Role::Planner, Role::Controller];

fn spec(role: Role) -> &'static NodeSpec {
    GRAPH.iter().find(|n| n.role == role).expect("a node of the graph")
}

fn order(role: Role) -> usize {
    NODES.iter().position(|&r| r == role).expect("a node of the graph")
}

/// The node that publishes `topic`, if a node does.
pub fn producer(topic: Topic) -> Option<Role> {
    GRAPH.iter().find(|n| n.outputs.contains(&topic)).map(|n| n.role)
}

/// The nodes that take `topic`, in lockstep order.
pub fn consumers(topic: Topic) -> impl Iterator<Item = Role> {
    GRAPH.iter().filter(move |n| n.inputs.contains(&topic)).map(|n| n.role)
}

/// Whether `consumer` comes after `producer` in one tick (physics, the clock, comes after
/// everyone as a consumer: the Command closes the tick).
fn downstream(producer: Role, consumer: Role) -> bool {
    consumer == Role::Physics || order(consumer) > order(producer)
}

/// The loop's nodes grouped into OS processes, each group in lockstep order.
///
/// Allowed: physics alone and the control nodes in runs that follow the chain (estimator |
/// planner | controller, or estimator, planner | controller, …), or all four in one process.
/// A group that skipped a node (estimator and controller without the planner) would wait, at
/// start-up, for a peer that waits for it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Grouping {
    processes: Vec<Vec<Role>>,
}

impl Default for Grouping {
    /// Four processes, one node each: the design card's stack.
    fn default() -> Self {
        Grouping { processes: NODES.iter().map(|&r| vec![r]).collect() }
    }
}

impl Grouping {
    /// `processes` checked: each node once, in runs of the lockstep order.
    pub fn new(processes: Vec<Vec<Role>>) -> Result<Self, String> {
        let mut seen = Vec::new();
        for group in &processes {
            if group.is_empty() {
                return Err("a process with no nodes".into());
            }
            for &role in group {
                if !NODES.contains(&role) {
                    return Err(format!(
                        "'{role}' is not a node of the control loop (one of {})",
                        NODES.map(Role::name).join(", ")
                    ));
                }
                if seen.contains(&role) {
                    return Err(format!("node '{role}' is in two processes"));
                }
                seen.push(role);
            }
            let mut sorted = group.clone();
            sorted.sort_by_key(|&r| order(r));
            if sorted != *group {
                return Err(format!(
                    "process [{}]: list its nodes in the loop's order ({})",
                    names(group),
                    names(&NODES)
                ));
            }
            let contiguous = group.windows(2).all(|w| order(w[1]) == order(w[0]) + 1);
            if !contiguous {
                return Err(format!(
                    "process [{}]: a process takes a run of the loop's nodes ({}) without a gap",
                    names(group),
                    names(&NODES)
                ));
            }
            if group.contains(&Role::Physics) && group.len() != 1 && group.len() != NODES.len() {
                return Err(format!("process [{}]: physics runs alone or with all three control nodes", names(group)));
            }
        }
        if let Some(missing) = NODES.iter().find(|r| !seen.contains(r)) {
            return Err(format!("no process hosts node '{missing}'; the loop needs {}", names(&NODES)));
        }
        Ok(Grouping { processes })
    }

    /// The groups, each in lockstep order.
    pub fn processes(&self) -> &[Vec<Role>] {
        &self.processes
    }

    /// The group hosting `role`.
    pub fn group_of(&self, role: Role) -> &[Role] {
        self.processes.iter().find(|g| g.contains(&role)).map(Vec::as_slice).unwrap_or(&[])
    }

    /// Whether `a` and `b` run in one process (so their hand-off is a call).
    pub fn together(&self, a: Role, b: Role) -> bool {
        self.group_of(a).contains(&b)
    }

    /// The node through which `group` takes `topic` from another process (its first consumer
    /// of it), or `None` when no node of the group takes it from outside.
    pub fn remote_reader(&self, group: &[Role], topic: Topic) -> Option<Role> {
        let from_inside = producer(topic).is_some_and(|p| group.contains(&p));
        (!from_inside).then(|| consumers(topic).find(|c| group.contains(c))).flatten()
    }

    /// The nodes, one per other process, that subscribe to `topic` from `producer`'s process.
    pub fn remote_subscribers(&self, topic: Topic) -> Vec<Role> {
        let Some(p) = producer(topic) else { return Vec::new() };
        self.processes.iter().filter(|g| !g.contains(&p)).filter_map(|g| self.remote_reader(g, topic)).collect()
    }

    /// What `group` waits for, at start-up, before it subscribes to its own inputs: the other
    /// processes' nodes downstream of it in the tick subscribed to its outputs. The wait runs
    /// from physics back up the chain, so when physics sees its Sensors subscribed, every
    /// process of the loop is listening.
    pub fn start_up_waits(&self, group: &[Role]) -> Vec<(Topic, Role)> {
        let mut waits = Vec::new();
        for &role in group {
            for &topic in spec(role).outputs {
                for reader in self.remote_subscribers(topic) {
                    let consumer_downstream =
                        consumers(topic).filter(|c| self.group_of(reader).contains(c)).any(|c| downstream(role, c));
                    if consumer_downstream && !waits.contains(&(topic, reader)) {
                        waits.push((topic, reader));
                    }
                }
            }
        }
        waits
    }

    /// The group that is one process with every node (no IPC on the loop).
    pub fn is_one_process(&self) -> bool {
        self.processes.len() == 1
    }
}

fn names(roles: &[Role]) -> String {
    roles.iter().map(|r| r.name()).collect::<Vec<_>>().join(", ")
}

/// `physics|estimator,planner,controller`: processes split by `|`, nodes by `,`.
impl FromStr for Grouping {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, String> {
        let processes = text
            .split('|')
            .map(|g| g.split(',').map(|n| n.trim().parse::<Role>()).collect::<Result<Vec<_>, _>>())
            .collect::<Result<Vec<_>, _>>()?;
        Grouping::new(processes)
    }
}

impl fmt::Display for Grouping {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let groups: Vec<String> =
            self.processes.iter().map(|g| g.iter().map(|r| r.name()).collect::<Vec<_>>().join(",")).collect();
        f.write_str(&groups.join("|"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Role::*;

    #[test]
    fn the_graph_closes_one_loop() {
        assert_eq!(producer(Topic::Sensors), Some(Physics));
        assert_eq!(producer(Topic::Command), Some(Controller));
        assert_eq!(producer(Topic::VelocityCommand), None);
        assert_eq!(consumers(Topic::Sensors).collect::<Vec<_>>(), vec![Estimator, Controller]);
        assert_eq!(consumers(Topic::Command).collect::<Vec<_>>(), vec![Physics, Planner]);
    }

    #[test]
    fn groupings_read_back_and_bad_ones_are_named() {
        for text in [
            "physics|estimator|planner|controller",
            "physics|estimator,planner,controller",
            "physics,estimator,planner,controller",
            "physics|estimator,planner|controller",
        ] {
            assert_eq!(text.parse::<Grouping>().unwrap().to_string(), text);
        }
        assert_eq!(Grouping::default().to_string(), "physics|estimator|planner|controller");
        let err = |t: &str| t.parse::<Grouping>().unwrap_err();
        assert!(
            err("physics|estimator,controller|planner").contains("without a gap"),
            "{}",
            err("physics|estimator,controller|planner")
        );
        assert!(err("physics|planner,estimator|controller").contains("loop's order"));
        assert!(err("physics,estimator|planner|controller").contains("physics runs alone"));
        assert!(err("physics|estimator|planner").contains("no process hosts node 'controller'"));
        assert!(err("physics|estimator|planner|controller|planner").contains("two processes"));
        assert!(err("physics|estimator,viewer|planner|controller").contains("not a node of the control loop"));
        assert!(err("physics|estimator|imu").contains("'imu' is not one of"));
    }

    #[test]
    fn four_processes_subscribe_and_wait_as_the_chain_runs() {
        let g = Grouping::default();
        assert_eq!(g.remote_subscribers(Topic::Sensors), vec![Estimator, Controller]);
        assert_eq!(g.remote_subscribers(Topic::Command), vec![Physics, Planner]);
        assert_eq!(g.start_up_waits(&[Physics]), vec![(Topic::Sensors, Estimator), (Topic::Sensors, Controller)]);
        assert_eq!(g.start_up_waits(&[Estimator]), vec![(Topic::Estimate, Planner)]);
        assert_eq!(g.start_up_waits(&[Planner]), vec![(Topic::Setpoint, Controller)]);
        // Not the planner on Command: it comes before the controller, and subscribes after it.
        assert_eq!(g.start_up_waits(&[Controller]), vec![(Topic::Command, Physics)]);
    }

    #[test]
    fn two_processes_hand_over_within_control_by_calls() {
        let g: Grouping = "physics|estimator,planner,controller".parse().unwrap();
        let control = g.group_of(Planner).to_vec();
        assert_eq!(control, vec![Estimator, Planner, Controller]);
        assert!(g.together(Estimator, Controller) && !g.together(Physics, Controller));
        assert_eq!(g.remote_reader(&control, Topic::Sensors), Some(Estimator));
        assert_eq!(g.remote_reader(&control, Topic::Estimate), None);
        assert_eq!(g.remote_reader(&control, Topic::Command), None);
        assert_eq!(g.remote_reader(&control, Topic::VelocityCommand), Some(Planner));
        assert_eq!(g.remote_subscribers(Topic::Sensors), vec![Estimator]);
        assert_eq!(g.start_up_waits(&[Physics]), vec![(Topic::Sensors, Estimator)]);
        assert_eq!(g.start_up_waits(&control), vec![(Topic::Command, Physics)]);
        let one: Grouping = "physics,estimator,planner,controller".parse().unwrap();
        assert!(one.is_one_process());
        assert!(one.start_up_waits(one.group_of(Physics)).is_empty());
    }
}
