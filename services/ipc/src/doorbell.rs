//! The lockstep chain's doorbell: iceoryx2's `ipc` service with its events on a process-shared
//! semaphore in the event's shared memory instead of a Unix datagram socket. A notification is
//! a `sem_post` (a futex wake when someone waits), a wait a `sem_timedwait`: no socket buffer,
//! no epoll. Such a listener has no file descriptor, so it cannot join a WaitSet: a process
//! waits on it alone, with a timeout (docs/engines.md, "The doorbell").
//!
//! iceoryx2-cal has such a trigger (`SemaphoreShmCountingBitSet`), but its timed wait on a
//! monotonic-clock semaphore polls (yields, then sleeps in growing steps): on 2 cores that takes
//! the core from the process it waits for. This one is the same trigger on a realtime-clock
//! semaphore, whose timed wait is `sem_timedwait` itself, a blocking futex wait.

use core::fmt::Debug;
use core::mem::MaybeUninit;
use core::ptr::NonNull;
use core::time::Duration;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_bb_lock_free::mpmc::counting_bit_set::RelocatableCountingBitSet;
use iceoryx2_bb_posix::clock::ClockType;
use iceoryx2_bb_posix::ipc_capable::{Handle, IpcCapable};
use iceoryx2_bb_posix::semaphore::{
    SemaphoreInterface, SemaphoreTimedWaitError, SemaphoreWaitError, UnnamedSemaphore, UnnamedSemaphoreBuilder,
    UnnamedSemaphoreHandle,
};
use iceoryx2_bb_system_types::file_name::FileName;
use iceoryx2_bb_system_types::path::Path;
use iceoryx2_cal::dynamic_storage::{posix_shared_memory, DynamicStorage};
use iceoryx2_cal::event::common::EventImpl;
use iceoryx2_cal::event::event_state::EventState;
use iceoryx2_cal::event::trigger::{Configuration, HandlerInterface, State, WaiterInterface};
use iceoryx2_cal::event::{ListenerCreateError, ListenerWaitError, NotifierNotifyError, NotifierOpenError};
use iceoryx2_cal::named_concept::{NamedConceptPathHintRemoveError, NamedConceptRemoveError};
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::*;
use std::marker::PhantomData;

use crate::wait::Wake;
use anyhow::{anyhow, Result};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::{NodeBuilder, NodeName, ServiceName};

/// A node of this process for its doorbells, in the run's doorbell folder.
pub type DoorbellNode = iceoryx2::node::Node<DoorbellIpc>;

/// Open this process's doorbell node (`name` as its iceoryx2 node is named).
pub fn open_doorbell_node(run_id: &str, name: &str) -> Result<DoorbellNode> {
    let config = crate::run_space::doorbell_config(run_id)?;
    let node_name = NodeName::new(name).map_err(|e| anyhow!("node name {name}: {e:?}"))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .create::<DoorbellIpc>()
        .map_err(|e| anyhow!("cannot create the doorbell node '{name}' of run {run_id}: {e:?}"))
}

fn event_service(
    node: &DoorbellNode,
    topic: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<DoorbellIpc>> {
    let name = format!("{topic}/doorbell");
    let service_name = ServiceName::new(&name).map_err(|e| anyhow!("service name {name}: {e:?}"))?;
    node.service_builder(&service_name)
        .event()
        .max_notifiers(quadvtc_shared::data::messages::services::MAX_TELEMETRY_PUBLISHERS)
        .max_listeners(quadvtc_shared::data::messages::services::MAX_SUBSCRIBERS)
        .max_nodes(quadvtc_shared::data::messages::services::MAX_NODES)
        .open_or_create()
        .map_err(|e| anyhow!("cannot open the doorbell of {topic}: {e:?}"))
}

/// The ringing end of `topic`'s doorbell.
pub fn bell(node: &DoorbellNode, topic: &str) -> Result<Notifier<DoorbellIpc>> {
    event_service(node, topic)?.notifier_builder().create().map_err(|e| anyhow!("doorbell notifier on {topic}: {e:?}"))
}

/// The listening end of `topic`'s doorbell.
pub fn door(node: &DoorbellNode, topic: &str) -> Result<Listener<DoorbellIpc>> {
    event_service(node, topic)?.listener_builder().create().map_err(|e| anyhow!("doorbell listener on {topic}: {e:?}"))
}

/// Wait on `door` for at most `timeout`: a ring, the timeout, or a stop request (a signal
/// ends `sem_timedwait` early; another signal reads as the timeout, as in [`crate::wait_once`]).
pub fn wait_at(door: &Listener<DoorbellIpc>, topic: &str, timeout: Duration) -> Result<Wake> {
    if crate::stop_requested() {
        return Ok(Wake::Terminate);
    }
    let rang = match door.timed_wait(|_| {}, timeout) {
        Ok(n) => n > 0,
        Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => false,
        Err(e) => return Err(anyhow!("doorbell of {topic}: {e:?}")),
    };
    Ok(match (crate::stop_requested(), rang) {
        (true, _) => Wake::Terminate,
        (false, true) => Wake::Notified,
        (false, false) => Wake::Timeout,
    })
}

/// The semaphore, in the event's shared memory.
#[derive(Debug)]
#[repr(C)]
pub struct DoorbellMgmt {
    handle: UnnamedSemaphoreHandle,
}

// SAFETY: the handle is a process-shared `sem_t` and its flags, made to live in shared memory
// (iceoryx2's own semaphore trigger keeps the same handle there).
unsafe impl ZeroCopySend for DoorbellMgmt {}

type Storage = posix_shared_memory::Storage<State<RelocatableCountingBitSet, DoorbellMgmt>>;

/// The notifying end: posts the listener's semaphore.
#[derive(Debug)]
pub struct DoorbellHandle<E: EventState, S: DynamicStorage<State<E, DoorbellMgmt>>> {
    semaphore: UnnamedSemaphore<'static>,
    _data: PhantomData<(E, S)>,
}

// SAFETY: a process-shared semaphore is made to be posted from any thread.
unsafe impl<E: EventState, S: DynamicStorage<State<E, DoorbellMgmt>>> Send for DoorbellHandle<E, S> {}
unsafe impl<E: EventState, S: DynamicStorage<State<E, DoorbellMgmt>>> Sync for DoorbellHandle<E, S> {}

impl<E: EventState, S: DynamicStorage<State<E, DoorbellMgmt>>> Abandonable for DoorbellHandle<E, S> {
    unsafe fn abandon_in_place(_this: NonNull<Self>) {}
}

impl<E: EventState, S: DynamicStorage<State<E, DoorbellMgmt>>> HandlerInterface<E, DoorbellMgmt, S>
    for DoorbellHandle<E, S>
{
    fn open(_name: &FileName, _config: &Configuration, mgmt: &DoorbellMgmt) -> Result<Self, NotifierOpenError> {
        if !mgmt.handle.is_initialized() {
            return Err(NotifierOpenError::InitializationNotYetFinalized);
        }
        if !mgmt.handle.is_inter_process_capable() {
            return Err(NotifierOpenError::InternalFailure);
        }
        // SAFETY: the handle lives in the event's shared memory as long as its listener does,
        // and is initialised and process-shared (checked above).
        let semaphore = unsafe {
            UnnamedSemaphore::from_ipc_handle(core::mem::transmute::<
                &UnnamedSemaphoreHandle,
                &'static UnnamedSemaphoreHandle,
            >(&mgmt.handle))
        };
        Ok(Self { semaphore, _data: PhantomData })
    }

    fn notify(&self) -> Result<(), NotifierNotifyError> {
        self.semaphore.post().map_err(|_| NotifierNotifyError::Disconnected)
    }
}

/// The listening end: owns the semaphore.
#[derive(Debug)]
pub struct DoorbellWaiter<E: EventState, S: DynamicStorage<State<E, DoorbellMgmt>>> {
    mgmt: *mut DoorbellMgmt,
    semaphore: UnnamedSemaphore<'static>,
    _data: PhantomData<(E, S)>,
}

// SAFETY: as for the handle; the waiter is used by one thread at a time (iceoryx2's listener).
unsafe impl<E: EventState, S: DynamicStorage<State<E, DoorbellMgmt>>> Send for DoorbellWaiter<E, S> {}
unsafe impl<E: EventState, S: DynamicStorage<State<E, DoorbellMgmt>>> Sync for DoorbellWaiter<E, S> {}

impl<E: EventState, S: DynamicStorage<State<E, DoorbellMgmt>>> Abandonable for DoorbellWaiter<E, S> {
    unsafe fn abandon_in_place(mut this: NonNull<Self>) {
        // SAFETY: called once, instead of drop.
        unsafe { core::ptr::drop_in_place(this.as_mut().mgmt) };
    }
}

impl<E: EventState, S: DynamicStorage<State<E, DoorbellMgmt>>> Drop for DoorbellWaiter<E, S> {
    fn drop(&mut self) {
        // SAFETY: the waiter created the handle in place and is its last user.
        unsafe { core::ptr::drop_in_place(self.mgmt) };
    }
}

fn wait_error(e: SemaphoreWaitError) -> ListenerWaitError {
    match e {
        SemaphoreWaitError::Interrupt => ListenerWaitError::InterruptSignal,
        _ => ListenerWaitError::InternalFailure,
    }
}

impl<E: EventState, S: DynamicStorage<State<E, DoorbellMgmt>>> WaiterInterface<E, DoorbellMgmt, S>
    for DoorbellWaiter<E, S>
{
    const IS_FILE_DESCRIPTOR_BASED: bool = false;

    unsafe fn remove(_name: &FileName, _config: &Configuration) -> Result<bool, NamedConceptRemoveError> {
        Ok(true)
    }

    fn remove_path_hint(_value: &Path) -> Result<(), NamedConceptPathHintRemoveError> {
        Ok(())
    }

    fn create(
        _name: &FileName,
        _config: &Configuration,
        mgmt: &mut MaybeUninit<DoorbellMgmt>,
    ) -> Result<Self, ListenerCreateError> {
        mgmt.write(DoorbellMgmt { handle: UnnamedSemaphoreHandle::new() });
        // SAFETY: written just above.
        let handle: &'static UnnamedSemaphoreHandle = unsafe { &*core::ptr::addr_of!((*mgmt.as_ptr()).handle) };
        let semaphore = UnnamedSemaphoreBuilder::new()
            .initial_value(0)
            .is_interprocess_capable(true)
            // The realtime clock's timed wait is sem_timedwait; the monotonic one's polls.
            .clock_type(ClockType::Realtime)
            .create(handle)
            .map_err(|_| ListenerCreateError::InternalFailure)?;
        Ok(Self { mgmt: mgmt.as_mut_ptr(), semaphore, _data: PhantomData })
    }

    fn try_wait(&self) -> Result<(), ListenerWaitError> {
        match self.semaphore.try_wait().map_err(wait_error)? {
            true => self.empty_buffer(),
            false => Ok(()),
        }
    }

    fn timed_wait(&self, timeout: Duration) -> Result<(), ListenerWaitError> {
        match self.semaphore.timed_wait(timeout) {
            Ok(true) => self.empty_buffer(),
            Ok(false) => Ok(()),
            Err(SemaphoreTimedWaitError::SemaphoreWaitError(e)) => Err(wait_error(e)),
            Err(_) => Err(ListenerWaitError::InternalFailure),
        }
    }

    fn blocking_wait(&self) -> Result<(), ListenerWaitError> {
        self.semaphore.blocking_wait().map_err(wait_error)?;
        self.empty_buffer()
    }

    fn empty_buffer(&self) -> Result<(), ListenerWaitError> {
        while self.semaphore.try_wait().map_err(wait_error)? {}
        Ok(())
    }
}

/// The doorbell's event concept.
pub type DoorbellEvent = EventImpl<
    RelocatableCountingBitSet,
    DoorbellMgmt,
    Storage,
    DoorbellHandle<RelocatableCountingBitSet, Storage>,
    DoorbellWaiter<RelocatableCountingBitSet, Storage>,
>;

/// `iceoryx2::service::ipc::Service` but for its event concept, [`DoorbellEvent`].
#[derive(Debug, Clone)]
pub struct DoorbellIpc {}

impl iceoryx2::service::Service for DoorbellIpc {
    type StaticStorage = static_storage::recommended::Ipc;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> = dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
    type Connection = zero_copy_connection::recommended::Ipc;
    type Event = DoorbellEvent;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> = arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<DoorbellIpc> for DoorbellIpc {}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    /// CPU time this thread has used.
    fn thread_cpu() -> Duration {
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: clock_gettime writes into the timespec we own.
        unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
    }

    /// A wait blocks in the kernel (iceoryx2-cal's own semaphore trigger polls: yields, then
    /// sleeps), ends at its timeout, and a ring from another process's node ends it at once.
    #[test]
    fn a_wait_blocks_without_using_the_core_and_a_ring_ends_it() {
        let run_id = format!("door{}", std::process::id());
        {
            let node = open_doorbell_node(&run_id, "waiter").unwrap();
            let listener = door(&node, "quadvtc/test").unwrap();
            let (start, cpu) = (Instant::now(), thread_cpu());
            assert_eq!(wait_at(&listener, "quadvtc/test", Duration::from_millis(200)).unwrap(), Wake::Timeout);
            let (waited, used) = (start.elapsed(), thread_cpu() - cpu);
            assert!(waited >= Duration::from_millis(200) && waited < Duration::from_millis(400), "{waited:?}");
            assert!(used < Duration::from_millis(5), "a 200-ms wait used {used:?} of CPU");

            let ringer = std::thread::spawn({
                let run_id = run_id.clone();
                move || {
                    let node = open_doorbell_node(&run_id, "ringer").unwrap();
                    let bell = bell(&node, "quadvtc/test").unwrap();
                    std::thread::sleep(Duration::from_millis(50));
                    bell.notify().unwrap();
                }
            });
            let start = Instant::now();
            assert_eq!(wait_at(&listener, "quadvtc/test", Duration::from_secs(5)).unwrap(), Wake::Notified);
            let woke = start.elapsed();
            assert!(woke >= Duration::from_millis(50) && woke < Duration::from_millis(150), "{woke:?}");
            ringer.join().unwrap();
            // The ring was taken: the next wait waits.
            assert_eq!(wait_at(&listener, "quadvtc/test", Duration::from_millis(20)).unwrap(), Wake::Timeout);
        }
        crate::remove_run_resources(&run_id);
        assert_eq!(crate::run_resources_left(&run_id), Vec::<String>::new());
    }
}
