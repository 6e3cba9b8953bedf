//! Topics: a publish-subscribe service plus an event service of the same name that wakes the
//! subscribers. [`Outbox`] stamps and sends, [`Inbox`] receives and counts the gaps.

use crate::doorbell::{self, DoorbellIpc, DoorbellNode};
use crate::wait::Wake;
use crate::{faults, monotonic_ns, Ipc};
use anyhow::{anyhow, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use quadvtc_shared::data::messages::{services, SeqStamp, Stamped};
use std::cell::Cell;
use std::time::Duration;

fn service_name(topic: &str) -> Result<ServiceName> {
    ServiceName::new(topic).map_err(|e| anyhow!("service name {topic}: {e:?}"))
}

fn event_service(node: &Node<Ipc>, topic: &str) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>> {
    node.service_builder(&service_name(topic)?)
        .event()
        .max_notifiers(services::MAX_TELEMETRY_PUBLISHERS)
        .max_listeners(services::MAX_SUBSCRIBERS)
        .max_nodes(services::MAX_NODES)
        .open_or_create()
        .map_err(|e| anyhow!("cannot open the event service {topic}: {e:?}"))
}

fn pubsub_service<T: Stamped>(
    node: &Node<Ipc>,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>> {
    let max_publishers = match T::TOPIC {
        services::TELEMETRY => services::MAX_TELEMETRY_PUBLISHERS,
        services::VELOCITY_COMMAND => services::MAX_COMMAND_PUBLISHERS,
        // One per node that takes live parameters.
        services::PARAM_CHANGE => services::MAX_TELEMETRY_PUBLISHERS,
        _ => services::MAX_PUBLISHERS,
    };
    node.service_builder(&service_name(T::TOPIC)?)
        .publish_subscribe::<T>()
        .history_size(services::HISTORY_SIZE)
        .subscriber_max_buffer_size(services::SUBSCRIBER_MAX_BUFFER_SIZE)
        .enable_safe_overflow(true)
        .max_publishers(max_publishers)
        .max_subscribers(services::MAX_SUBSCRIBERS)
        .max_nodes(services::MAX_NODES)
        .open_or_create()
        .map_err(|e| anyhow!("cannot open the publish-subscribe service {}: {e:?}", T::TOPIC))
}

/// The sending end of a topic: publisher plus the notifier that wakes its subscribers.
pub struct Outbox<T: Stamped> {
    publisher: Publisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
    pubsub: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>,
    stamp: SeqStamp,
    /// Where each sent sample is also recorded (`RUN_DIR/record/`), if anywhere.
    recorder: Option<Box<dyn SampleSink<T>>>,
    /// Samples stamped and held for [`Outbox::flush`] ([`Outbox::hold_until_flushed`]).
    held: Option<Vec<T>>,
    /// The topic's lockstep doorbell, rung after the notification ([`Outbox::ring_doorbell`]).
    doorbell: Option<Notifier<DoorbellIpc>>,
}

/// A recording of what an [`Outbox`] sends.
pub trait SampleSink<T> {
    fn write(&mut self, sample: &T) -> Result<(), quadvtc_shared::data::record::RecordError>;
    fn finish(&mut self) -> Result<(), quadvtc_shared::data::record::RecordError>;
}

impl<T: quadvtc_shared::data::record::Recorded> SampleSink<T> for quadvtc_shared::data::record::Recorder<T> {
    fn write(&mut self, sample: &T) -> Result<(), quadvtc_shared::data::record::RecordError> {
        quadvtc_shared::data::record::Recorder::write(self, sample)
    }
    fn finish(&mut self) -> Result<(), quadvtc_shared::data::record::RecordError> {
        quadvtc_shared::data::record::Recorder::finish(self)
    }
}

impl<T: Stamped> Outbox<T> {
    pub fn open(node: &Node<Ipc>) -> Result<Self> {
        let pubsub = pubsub_service::<T>(node)?;
        let publisher = pubsub.publisher_builder().create().map_err(|e| anyhow!("publisher on {}: {e:?}", T::TOPIC))?;
        let notifier = event_service(node, T::TOPIC)?
            .notifier_builder()
            .create()
            .map_err(|e| anyhow!("notifier on {}: {e:?}", T::TOPIC))?;
        Ok(Outbox {
            publisher,
            notifier,
            pubsub,
            stamp: SeqStamp::default(),
            recorder: None,
            held: None,
            doorbell: None,
        })
    }

    /// Stamp `value` (sequence number, tick, sim time, send time), publish it and wake the
    /// subscribers; returns it as sent, for a node in this process to take by a call.
    pub fn send(&mut self, value: T, tick: u64, sim_time: f64) -> Result<T> {
        let value = self.stamp.stamp(value, tick, sim_time, monotonic_ns());
        match &mut self.held {
            Some(held) => held.push(value),
            None => self.publish(&value)?,
        }
        Ok(value)
    }

    fn publish(&mut self, value: &T) -> Result<()> {
        if let Some(recorder) = &mut self.recorder {
            // A recording that cannot be written (a full disk) ends; the control loop goes on.
            if let Err(e) = recorder.write(value) {
                tracing::error!("the recording of {} stops: {e}", T::TOPIC);
                self.recorder = None;
            }
        }
        let sample = self.publisher.loan_uninit().map_err(|e| anyhow!("loan on {}: {e:?}", T::TOPIC))?;
        sample.write_payload(*value).send().map_err(|e| anyhow!("send on {}: {e:?}", T::TOPIC))?;
        self.notifier.notify().map_err(|e| anyhow!("notify on {}: {e:?}", T::TOPIC))?;
        if let Some(doorbell) = &self.doorbell {
            doorbell.notify().map_err(|e| anyhow!("doorbell on {}: {e:?}", T::TOPIC))?;
        }
        Ok(())
    }

    /// From now on, ring the topic's doorbell too ([`crate::doorbell`]): the next node of a
    /// lockstep chain waits on it. A doorbell nobody listens to costs next to nothing.
    pub fn ring_doorbell(&mut self, node: &DoorbellNode) -> Result<()> {
        self.doorbell = Some(doorbell::bell(node, T::TOPIC)?);
        Ok(())
    }

    /// From now on, [`Outbox::send`] stamps and returns each sample but publishes it only at the
    /// next [`Outbox::flush`]: a topic whose node's next node runs in the same process (it takes
    /// the sample by a call) is read only beside the loop (viewer, bridge, recording), and is
    /// published once the tick's Command is out.
    pub fn hold_until_flushed(&mut self) {
        self.held = Some(Vec::with_capacity(16));
    }

    /// Publish what [`Outbox::send`] held, in order.
    pub fn flush(&mut self) -> Result<()> {
        let Some(mut held) = self.held.take() else { return Ok(()) };
        let published = held.iter().try_for_each(|v| self.publish(v));
        held.clear();
        self.held = Some(held);
        published
    }

    /// Record every sample sent from now on, as sent (stamped), into `recorder`.
    pub fn record_into(&mut self, recorder: impl SampleSink<T> + 'static) {
        self.recorder = Some(Box::new(recorder));
    }

    /// Write out what the recording has buffered (at the end of the run).
    pub fn finish_recording(&mut self) -> Result<()> {
        if let Some(r) = &mut self.recorder {
            r.finish().map_err(|e| anyhow!("{e}"))?;
        }
        Ok(())
    }

    /// [`Outbox::send`], unless a drop fault takes this sample: then it is lost — its sequence
    /// number is used and nothing is sent, so the receivers see a gap as after a real loss.
    /// Returns the sample as sent, `None` when it was lost.
    pub fn send_unless_dropped(
        &mut self,
        value: T,
        tick: u64,
        sim_time: f64,
        faults: &mut faults::Faults,
    ) -> Result<Option<T>> {
        if faults.drop_now(sim_time) {
            self.stamp.skip();
            return Ok(None);
        }
        self.send(value, tick, sim_time).map(Some)
    }

    /// Subscribers currently connected to this topic.
    pub fn subscribers(&self) -> usize {
        self.pubsub.dynamic_config().number_of_subscribers()
    }

    /// Whether the run's node named `node` (e.g. `planner`) has subscribed to this topic. A
    /// count of subscribers is not enough to start on: the viewer, the bridge or a tool may have
    /// subscribed first, and a first sample sent before the consumer it is for subscribes is lost.
    pub fn subscribed_by(&self, run_id: &str, node: &str) -> bool {
        let Ok(ids) = crate::peers::node_ids_named(run_id, node) else { return false };
        let mut found = false;
        self.pubsub.dynamic_config().list_subscribers(|details| {
            found |= ids.contains(&details.node_id);
            if found {
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        });
        found
    }
}

/// The receiving end of a topic: subscriber plus the listener a WaitSet waits on; counts what
/// arrives and the gaps in the sequence numbers.
pub struct Inbox<T: Stamped> {
    // The listener is created before the subscriber: once a publisher sees the subscriber,
    // its notifications reach the listener too.
    /// `None` for an inbox read on a timer ([`Inbox::open_polled`]) or woken by its doorbell
    /// ([`Inbox::open_on_doorbell`]).
    listener: Option<Listener<Ipc>>,
    /// The topic's lockstep doorbell, for an inbox its process waits on alone.
    doorbell: Option<Listener<DoorbellIpc>>,
    subscriber: Subscriber<Ipc, T, ()>,
    pubsub: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>,
    // Cells: a WaitSet guard holds `&self.listener` for the whole loop, so receiving works on `&self`.
    last_seq: Cell<Option<u64>>,
    first_seq: Cell<Option<u64>>,
    received: Cell<u64>,
    seq_gaps: Cell<u64>,
}

impl<T: Stamped> Inbox<T> {
    pub fn open(node: &Node<Ipc>) -> Result<Self> {
        let listener = event_service(node, T::TOPIC)?
            .listener_builder()
            .create()
            .map_err(|e| anyhow!("listener on {}: {e:?}", T::TOPIC))?;
        Self::with(Some(listener), None, node, services::SUBSCRIBER_BUFFER_SIZE)
    }

    /// An inbox its process waits on alone, through the topic's doorbell ([`Inbox::wait`]):
    /// the lockstep chain's next input. It has no WaitSet listener.
    pub fn open_on_doorbell(node: &Node<Ipc>, doorbell: &DoorbellNode) -> Result<Self> {
        let door = doorbell::door(doorbell, T::TOPIC)?;
        Self::with(None, Some(door), node, services::SUBSCRIBER_BUFFER_SIZE)
    }

    /// An inbox its owner reads on a timer, without a listener: the publisher's notification
    /// wakes nobody (the viewer: a wake-up across cores on every tick of the control path costs
    /// that path tens of µs; the controller's Sensors: a wake-up before the estimator's costs the
    /// chain a switch; docs/benchmarks.md).
    pub fn open_polled(node: &Node<Ipc>) -> Result<Self> {
        Self::with(None, None, node, services::SUBSCRIBER_MAX_BUFFER_SIZE)
    }

    fn with(
        listener: Option<Listener<Ipc>>,
        doorbell: Option<Listener<DoorbellIpc>>,
        node: &Node<Ipc>,
        buffer: usize,
    ) -> Result<Self> {
        let pubsub = pubsub_service::<T>(node)?;
        let subscriber = pubsub
            .subscriber_builder()
            .buffer_size(buffer)
            .create()
            .map_err(|e| anyhow!("subscriber on {}: {e:?}", T::TOPIC))?;
        Ok(Inbox {
            listener,
            doorbell,
            subscriber,
            pubsub,
            last_seq: Cell::new(None),
            first_seq: Cell::new(None),
            received: Cell::new(0),
            seq_gaps: Cell::new(0),
        })
    }

    /// The listener to attach to a WaitSet. Panics for an inbox opened with
    /// [`Inbox::open_polled`] or [`Inbox::open_on_doorbell`], which have none (a programming
    /// error, not an input).
    pub fn listener(&self) -> &Listener<Ipc> {
        self.listener.as_ref().expect("a polled or doorbell inbox has no WaitSet listener")
    }

    /// Whether this inbox is woken by its doorbell ([`Inbox::open_on_doorbell`]).
    pub fn on_doorbell(&self) -> bool {
        self.doorbell.is_some()
    }

    /// Wait for the doorbell at most `timeout`. An inbox without one waits out the timeout.
    pub fn wait(&self, timeout: Duration) -> Result<Wake> {
        match &self.doorbell {
            Some(door) => doorbell::wait_at(door, T::TOPIC, timeout),
            None => {
                std::thread::sleep(timeout);
                Ok(Wake::Timeout)
            }
        }
    }

    /// Consume the wake-ups and every waiting sample; return them in order.
    pub fn receive_all(&self, out: &mut Vec<T>) -> Result<()> {
        if let Some(listener) = &self.listener {
            listener.try_wait(|_| {}).map_err(|e| anyhow!("listener on {}: {e:?}", T::TOPIC))?;
        }
        if let Some(door) = &self.doorbell {
            door.try_wait(|_| {}).map_err(|e| anyhow!("doorbell on {}: {e:?}", T::TOPIC))?;
        }
        while let Some(sample) = self.subscriber.receive().map_err(|e| anyhow!("receive on {}: {e:?}", T::TOPIC))? {
            let value = *sample;
            let seq = value.header().seq;
            if let Some(last) = self.last_seq.get() {
                if seq > last + 1 {
                    self.seq_gaps.set(self.seq_gaps.get() + seq - last - 1);
                }
            }
            if self.first_seq.get().is_none() {
                self.first_seq.set(Some(seq));
            }
            self.last_seq.set(Some(seq));
            self.received.set(self.received.get() + 1);
            out.push(value);
        }
        Ok(())
    }

    /// Samples received so far.
    pub fn received(&self) -> u64 {
        self.received.get()
    }

    /// Samples missing from the sequence so far (between the first received and the last).
    pub fn seq_gaps(&self) -> u64 {
        self.seq_gaps.get()
    }

    /// Samples published before the first one this inbox received (sequence numbers start at 0):
    /// lost to a subscriber that was slow to start reading, or skipped by one that joined late.
    pub fn missed_before_first(&self) -> u64 {
        self.first_seq.get().unwrap_or(0)
    }

    /// Publishers currently connected to this topic.
    pub fn publishers(&self) -> usize {
        self.pubsub.dynamic_config().number_of_publishers()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{open_node, remove_run_resources, run_resources_left};

    #[test]
    fn samples_lost_before_the_first_read_and_between_reads_are_counted() {
        use quadvtc_shared::data::messages::Estimate;
        let run_id = format!("unit{}", std::process::id());
        {
            let node = open_node(&run_id, "counting").unwrap();
            let mut outbox = Outbox::<Estimate>::open(&node).unwrap();
            let inbox = Inbox::<Estimate>::open(&node).unwrap();
            let extra = 4;
            let sent = services::SUBSCRIBER_BUFFER_SIZE as u64 + extra;
            for tick in 0..sent {
                outbox.send(Estimate::default(), tick, tick as f64 * 1e-3).unwrap();
            }
            let mut got = Vec::new();
            inbox.receive_all(&mut got).unwrap();
            // Safe overflow kept the newest samples: the oldest `extra` never arrived.
            assert_eq!(got.len() as u64, services::SUBSCRIBER_BUFFER_SIZE as u64);
            assert_eq!(inbox.missed_before_first(), extra);
            assert_eq!(inbox.seq_gaps(), 0);
            for tick in sent..sent + 20 {
                outbox.send(Estimate::default(), tick, 0.0).unwrap();
            }
            got.clear();
            inbox.receive_all(&mut got).unwrap();
            assert_eq!(inbox.seq_gaps(), 4, "20 sent into a buffer of 16");
            assert_eq!(inbox.missed_before_first() + inbox.seq_gaps() + inbox.received(), sent + 20);
        }
        assert!(remove_run_resources(&run_id) > 0);
        assert_eq!(run_resources_left(&run_id), Vec::<String>::new());
    }
}
