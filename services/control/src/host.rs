//! One process of the loop: the ports of the control nodes it runs, stepped in the loop's order
//! on each wake-up ([`Chain`]), and the service loop around them ([`host`]).
//!
//! Within the process a node's output goes to the next node by a call, stamped as the topic
//! would stamp it (and still published, for the viewer, the bridge and the recording); from
//! another process it comes on the topic's inbox. Which is which, and who waits for whom at
//! start-up, the run's [`Grouping`] says.

use crate::controller::{ControllerPort, SeqGaps};
use crate::estimator::EstimatorPort;
use crate::planner::PlannerPort;
use anyhow::{anyhow, Result};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use quadvtc_ipc::doorbell::{open_doorbell_node, DoorbellNode};
use quadvtc_ipc::service::{waitset_on, Service};
use quadvtc_ipc::{monotonic_ns, new_waitset, open_node, physics_running, Ended, Handled, Inbox, Ipc, Waiting, Wake};
use quadvtc_shared::data::messages::{Command, Estimate, Sensors, Setpoint, VelocityCommand};
use quadvtc_shared::run::graph::{Grouping, Topic};
use quadvtc_shared::run::options::Role;
use std::time::{Duration, Instant};

/// The inputs a process takes from other processes: one inbox per topic, opened on the iceoryx2
/// node of its first node that takes it.
#[derive(Default)]
pub struct Inboxes {
    sensors: Option<Inbox<Sensors>>,
    estimate: Option<Inbox<Estimate>>,
    setpoint: Option<Inbox<Setpoint>>,
    command: Option<Inbox<Command>>,
    velocity: Option<Inbox<VelocityCommand>>,
}

fn gaps<T: quadvtc_shared::data::messages::Stamped>(inbox: &Option<Inbox<T>>) -> u64 {
    inbox.as_ref().map_or(0, Inbox::seq_gaps)
}

impl Inboxes {
    /// Open the inboxes of what `nodes` take from other processes. Returns the listeners that
    /// wake the process: the first node's input on the chain (Sensors for the estimator, Estimate
    /// for the planner, Setpoint for the controller). Other inputs are read on those wake-ups.
    ///
    /// With a `doorbell` (a lockstep run), the waking input comes on its doorbell instead
    /// ([`Inbox::open_on_doorbell`]), and the process waits on it alone ([`Inboxes::doorbell`]).
    pub fn open(
        grouping: &Grouping,
        nodes: &[Role],
        ipc: &[(Role, &Node<Ipc>)],
        doorbell: Option<&DoorbellNode>,
    ) -> Result<Inboxes> {
        let mut inboxes = Inboxes::default();
        let node_of = |role: Role| ipc.iter().find(|(r, _)| *r == role).map(|(_, n)| *n).expect("a hosted node");
        let first = nodes[0];
        let reader = |topic| grouping.remote_reader(nodes, topic);
        // Sensors wake the process when its first node is the estimator.
        let woken_by_sensors = first == Role::Estimator;
        fn waking<T: quadvtc_shared::data::messages::Stamped>(
            node: &Node<Ipc>,
            doorbell: Option<&DoorbellNode>,
        ) -> Result<Inbox<T>> {
            match doorbell {
                Some(d) => Inbox::open_on_doorbell(node, d),
                None => Inbox::open(node),
            }
        }
        // Opened in the loop's reverse order: a node subscribes once what it feeds listens.
        if let Some(r) = reader(Topic::Setpoint) {
            inboxes.setpoint = Some(match first == Role::Controller {
                true => waking(node_of(r), doorbell)?,
                false => Inbox::open(node_of(r))?,
            });
        }
        if let Some(r) = reader(Topic::Command) {
            // Read with every estimate, never waited for: a listener would cost the controller a
            // notification it sends each tick to nobody who waits.
            inboxes.command = Some(Inbox::open_polled(node_of(r))?);
        }
        if let Some(r) = reader(Topic::VelocityCommand) {
            // Read with every estimate: a velocity command takes effect at the next tick.
            inboxes.velocity = Some(Inbox::open_polled(node_of(r))?);
        }
        if let Some(r) = reader(Topic::Estimate) {
            inboxes.estimate = Some(match first == Role::Planner {
                true => waking(node_of(r), doorbell)?,
                false => Inbox::open(node_of(r))?,
            });
        }
        if let Some(r) = reader(Topic::Sensors) {
            // A controller alone reads Sensors when a set-point wakes it, or by its deadline: a
            // wake-up on Sensors too would come before the estimator's and cost a switch.
            inboxes.sensors = Some(match woken_by_sensors {
                true => waking(node_of(r), doorbell)?,
                false => Inbox::open_polled(node_of(r))?,
            });
        }
        Ok(inboxes)
    }

    /// The listeners that wake this process (see [`Inboxes::open`]); none when its waking input
    /// comes on a doorbell.
    pub fn wake_listeners(&self, first: Role) -> Vec<&Listener<Ipc>> {
        let listener = match first {
            Role::Estimator => self.sensors.as_ref().filter(|i| !i.on_doorbell()).map(Inbox::listener),
            Role::Planner => self.estimate.as_ref().filter(|i| !i.on_doorbell()).map(Inbox::listener),
            Role::Controller => self.setpoint.as_ref().filter(|i| !i.on_doorbell()).map(Inbox::listener),
            _ => None,
        };
        listener.into_iter().collect()
    }

    /// The wait on this process's waking input, when it comes on a doorbell.
    pub fn doorbell(&self, first: Role) -> Option<Box<dyn Fn(Duration) -> Result<Wake> + '_>> {
        fn on<T: quadvtc_shared::data::messages::Stamped>(
            inbox: &Option<Inbox<T>>,
        ) -> Option<Box<dyn Fn(Duration) -> Result<Wake> + '_>> {
            let inbox = inbox.as_ref().filter(|i| i.on_doorbell())?;
            Some(Box::new(move |timeout| inbox.wait(timeout)))
        }
        match first {
            Role::Estimator => on(&self.sensors),
            Role::Planner => on(&self.estimate),
            Role::Controller => on(&self.setpoint),
            _ => None,
        }
    }

    /// Whether the process's upstream is still there: the run is over when it is not. A
    /// restarted estimator leaves the Estimate topic without a publisher for a moment, so a
    /// planner first looks for physics, the run's clock, too.
    pub fn upstream_connected(&self, run_id: &str) -> bool {
        if let Some(inbox) = &self.sensors {
            return inbox.publishers() > 0;
        }
        self.estimate.as_ref().is_some_and(|i| i.publishers() > 0) || physics_running(run_id)
    }
}

/// The control nodes of one process, in the loop's order, with their inputs and the samples of
/// one wake-up (kept: no allocation per tick).
pub struct Chain {
    estimator: Option<EstimatorPort>,
    planner: Option<PlannerPort>,
    controller: Option<ControllerPort>,
    sensors: Vec<Sensors>,
    estimates: Vec<Estimate>,
    setpoints: Vec<Setpoint>,
    commands: Vec<Command>,
    velocity: Vec<VelocityCommand>,
    /// The controller's Commands for a planner in this process: it sees them with the next
    /// estimate, as it would read them from its inbox.
    commands_for_planner: Vec<Command>,
    /// What the controller sent this wake-up.
    sent: Vec<Command>,
}

impl Chain {
    /// The ports of `nodes` (one process of `s.args.grouping`), their outputs open; each port on
    /// the iceoryx2 node of its own name in `ipc`. Inputs are opened by [`Inboxes::open`].
    pub fn open(s: &Service, nodes: &[Role], ipc: &[(Role, &Node<Ipc>)]) -> Result<Chain> {
        let node_of = |role: Role| ipc.iter().find(|(r, _)| *r == role).map(|(_, n)| *n);
        let mut chain = Chain {
            estimator: None,
            planner: None,
            controller: None,
            sensors: Vec::with_capacity(16),
            estimates: Vec::with_capacity(16),
            setpoints: Vec::with_capacity(16),
            commands: Vec::with_capacity(16),
            velocity: Vec::with_capacity(16),
            commands_for_planner: Vec::with_capacity(16),
            sent: Vec::with_capacity(16),
        };
        for &role in nodes {
            let Some(node) = node_of(role) else { continue };
            match role {
                Role::Estimator => chain.estimator = Some(EstimatorPort::open(s, node)?),
                Role::Planner => chain.planner = Some(PlannerPort::open(s, node)?),
                Role::Controller => chain.controller = Some(ControllerPort::open(s, node)?),
                _ => {}
            }
        }
        // An output the next node takes by a call goes out after the tick's Command.
        if let (Some(e), true) = (&mut chain.estimator, nodes.contains(&Role::Planner)) {
            e.estimate_out.hold_until_flushed();
        }
        if let (Some(p), true) = (&mut chain.planner, nodes.contains(&Role::Controller)) {
            p.setpoint_out.hold_until_flushed();
        }
        Ok(chain)
    }

    /// Ring each output's doorbell from now on, for the next node of a lockstep chain.
    pub fn ring_doorbells(&mut self, doorbell: &DoorbellNode) -> Result<()> {
        if let Some(p) = &mut self.estimator {
            p.estimate_out.ring_doorbell(doorbell)?;
        }
        if let Some(p) = &mut self.planner {
            p.setpoint_out.ring_doorbell(doorbell)?;
        }
        if let Some(p) = &mut self.controller {
            p.command_out.ring_doorbell(doorbell)?;
        }
        Ok(())
    }

    /// Whether `reader` (a node of another process) has subscribed to this process's `topic`.
    fn subscribed_by(&self, run_id: &str, topic: Topic, reader: Role) -> bool {
        let name = reader.name();
        match topic {
            Topic::Estimate => self.estimator.as_ref().is_some_and(|p| p.estimate_out.subscribed_by(run_id, name)),
            Topic::Setpoint => self.planner.as_ref().is_some_and(|p| p.setpoint_out.subscribed_by(run_id, name)),
            Topic::Command => self.controller.as_ref().is_some_and(|p| p.command_out.subscribed_by(run_id, name)),
            _ => false,
        }
    }

    /// One wake-up: take what arrived from other processes (and `local_sensors`, from physics
    /// in this process), step the nodes in the loop's order, each node's answer handed to the
    /// next by a call. The Commands the controller sent are in [`Chain::sent`].
    pub fn wake(&mut self, inboxes: &Inboxes, local_sensors: Option<&Sensors>) -> Result<Handled> {
        self.sensors.clear();
        self.estimates.clear();
        self.setpoints.clear();
        self.commands.clear();
        self.velocity.clear();
        self.sent.clear();
        if let Some(s) = local_sensors {
            self.sensors.push(*s);
        }
        if let Some(inbox) = &inboxes.sensors {
            inbox.receive_all(&mut self.sensors)?;
        }
        if let Some(inbox) = &inboxes.estimate {
            inbox.receive_all(&mut self.estimates)?;
        }
        let took_ns = monotonic_ns();
        let mut progressed = !self.sensors.is_empty() || !self.estimates.is_empty();

        if let Some(port) = &mut self.estimator {
            let gaps = gaps(&inboxes.sensors);
            for sensors in &self.sensors {
                if let Some(estimate) = port.step(sensors, took_ns, gaps)? {
                    self.estimates.push(estimate);
                }
            }
            port.tend()?;
        }
        if let Some(port) = &mut self.planner {
            if let Some(inbox) = &inboxes.command {
                inbox.receive_all(&mut self.commands)?;
            }
            self.commands.append(&mut self.commands_for_planner);
            if let Some(inbox) = &inboxes.velocity {
                inbox.receive_all(&mut self.velocity)?;
            }
            port.inputs(&self.commands, &self.velocity);
            let took_ns = if inboxes.estimate.is_some() { took_ns } else { monotonic_ns() };
            let gaps = gaps(&inboxes.estimate);
            for estimate in &self.estimates {
                if let Some(setpoint) = port.step(estimate, took_ns, gaps)? {
                    self.setpoints.push(setpoint);
                }
            }
            port.tend()?;
        }
        let mut wake_by = None;
        if let Some(port) = &mut self.controller {
            if let Some(inbox) = &inboxes.setpoint {
                inbox.receive_all(&mut self.setpoints)?;
            }
            progressed |= !self.setpoints.is_empty();
            let gaps = SeqGaps { sensors: gaps(&inboxes.sensors), setpoints: gaps(&inboxes.setpoint) };
            let wake_by_ns = port.step(&self.sensors, &self.setpoints, gaps, &mut self.sent)?;
            progressed |= port.answered();
            if self.planner.is_some() {
                self.commands_for_planner.extend_from_slice(&self.sent);
            }
            port.tend()?;
            // With the estimator and the planner in this process, each tick's set-point comes in
            // the wake-up that brings its Sensors: no deadline to wait for.
            let setpoint_with_sensors = self.estimator.is_some() && self.planner.is_some();
            wake_by = wake_by_ns
                .filter(|_| !setpoint_with_sensors)
                .map(|at| Instant::now() + Duration::from_nanos(at.saturating_sub(monotonic_ns())));
        }
        if let Some(port) = &mut self.estimator {
            port.estimate_out.flush()?;
        }
        if let Some(port) = &mut self.planner {
            port.setpoint_out.flush()?;
        }
        Ok(Handled { progressed, wake_by })
    }

    /// The Commands the controller sent on the last wake-up.
    pub fn sent(&self) -> &[Command] {
        &self.sent
    }

    /// The end of the run: each node's files written out and its stats file.
    pub fn finish(self, s: &Service, ended: Ended, inboxes: &Inboxes) -> Result<()> {
        let sensors_gaps = gaps(&inboxes.sensors);
        if let Some(port) = self.estimator {
            port.finish(s, ended, sensors_gaps)?;
        }
        if let Some(port) = self.planner {
            port.finish(s, ended, gaps(&inboxes.estimate))?;
        }
        if let Some(port) = self.controller {
            port.finish(s, ended, SeqGaps { sensors: sensors_gaps, setpoints: gaps(&inboxes.setpoint) })?;
        }
        Ok(())
    }
}

/// The iceoryx2 nodes of `nodes`, one per node and named as it (peers, live parameters and
/// the start-up checks find each node by its name): the service's own first.
pub fn open_nodes(s: &Service, nodes: &[Role]) -> Result<Vec<(Role, Node<Ipc>)>> {
    nodes[1..].iter().map(|&r| Ok((r, open_node(&s.args.run_id, r.name())?))).collect()
}

/// Run the control nodes `nodes` (one process of the run's grouping) until the run ends.
pub fn host(s: Service, nodes: Vec<Role>) -> Result<()> {
    if nodes.contains(&Role::Physics) {
        return Err(anyhow!("physics runs in quadvtc-physics (--nodes physics,...), not in a control process"));
    }
    let others = open_nodes(&s, &nodes)?;
    let mut ipc: Vec<(Role, &Node<Ipc>)> = vec![(nodes[0], &s.node)];
    ipc.extend(others.iter().map(|(r, n)| (*r, n)));
    let grouping = s.args.grouping.clone();

    let mut chain = Chain::open(&s, &nodes, &ipc)?;
    for (topic, reader) in grouping.start_up_waits(&nodes) {
        let what = format!("the {reader} to subscribe to {topic:?}");
        s.wait_for(&what, || chain.subscribed_by(&s.args.run_id, topic, reader))?;
    }
    // A lockstep chain hands each tick on by doorbells: a futex wake instead of a socket and
    // epoll (docs/engines.md, "The doorbell").
    let doorbell = match s.args.rings_doorbells() {
        true => Some(open_doorbell_node(&s.args.run_id, nodes[0].name())?),
        false => None,
    };
    if let Some(d) = &doorbell {
        chain.ring_doorbells(d)?;
    }
    let inboxes = Inboxes::open(&grouping, &nodes, &ipc, doorbell.as_ref())?;
    let waitset = new_waitset()?;
    let _guards = waitset_on(&waitset, &inboxes.wake_listeners(nodes[0]))?;
    let run_id = &s.args.run_id;
    let waiting = inboxes.doorbell(nodes[0]);
    let waiting = match &waiting {
        Some(wait) => Waiting::Doorbell(wait.as_ref()),
        None => Waiting::WaitSet(&waitset),
    };
    let ended = s.serve_on(waiting, || inboxes.upstream_connected(run_id), || chain.wake(&inboxes, None))?;
    chain.finish(&s, ended, &inboxes)
}
