//! Opening colearn's iceoryx2 services, the one way every process must agree
//! on: the same names, payload types and capacities (iceoryx2 refuses to open
//! a service created with other ones), and one wake-up event per receiving
//! role, which a sender notifies after it publishes, so that an idle process
//! sleeps instead of spinning.
//!
//! It knows the message types and the transport, nothing of what the
//! processes do with the messages.
//!
//! A namespace is an iceoryx2 domain ([`domain_config`]): its processes'
//! files carry a prefix of the namespace's, so a process of one namespace
//! neither sees nor opens another's services or shared memory (a fleet over
//! zenoh gives each robot and the archive its own, as on separate hosts).
//!
//! - [`upload`]: episode upload by request-response, robot and archive side.
//! - [`argv`]: a process's command line from its typed arguments.
//! - [`control`]: swap requests to a running supervisor.
//! - [`cpu`]: pinning processes and threads to CPUs.
//! - [`spin`]: polling, for a bounded while, for a message that is due.
//! - [`Error`]: what can go wrong, typed (a service of another
//!   configuration, no pipeline running, a transport failure, ...).

pub mod argv;
pub mod control;
pub mod cpu;
mod error;
pub mod log;
pub mod spin;
pub mod upload;

use std::fmt::Debug;
use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::Builder as PublishSubscribeBuilder;
use ipc_types::{
    GaitPrediction, Health, MessageHeader, PredictionTableHeader, ProcessRole, ProcessState,
    ServiceNames, Topic, capacity,
};

pub use error::{Error, PortError, Result, ServiceError};

/// Publishers deliver their history to a subscriber that joined late (a
/// restarted process) only when they connect to it: on their next send, or
/// when asked. An idle publisher must be asked, see [`connect_late_joiners`].
pub use iceoryx2::port::update_connections::UpdateConnections;

/// Connects `publishers` to subscribers that joined since their last send,
/// delivering their history: call it when a waiting process is idle (its
/// sleep timed out), off the loop's critical path.
pub fn connect_late_joiners(publishers: &[&dyn UpdateConnections]) -> Result<()> {
    for p in publishers {
        p.update_connections()?;
    }
    Ok(())
}

/// The transport every process uses.
pub type Service = ipc::Service;
/// A publisher of fixed-size messages.
pub type FixedPublisher<T> = Publisher<Service, T, ()>;
/// A subscriber of fixed-size messages.
pub type FixedSubscriber<T> = Subscriber<Service, T, ()>;
/// A publisher of prediction tables.
pub type TablePublisher = Publisher<Service, [GaitPrediction], PredictionTableHeader>;
/// A subscriber of prediction tables.
pub type TableSubscriber = Subscriber<Service, [GaitPrediction], PredictionTableHeader>;
/// A mixture learner's publisher of mixture weights.
pub type WeightsPublisher = Publisher<Service, [f64], ipc_types::MixtureWeightsHeader>;
/// A subscriber of mixture weights.
pub type WeightsSubscriber = Subscriber<Service, [f64], ipc_types::MixtureWeightsHeader>;
/// The archive's adaptation-system publisher (artifact bytes).
pub type SystemPublisher = Publisher<Service, [u8], ipc_types::AdaptationSystemHeader>;
/// A learner's adaptation-system subscriber.
pub type SystemSubscriber = Subscriber<Service, [u8], ipc_types::AdaptationSystemHeader>;
/// What wakes a process: a notifier of its inbox ([`Ports::waker`]).
pub type Waker = Notifier<Service>;
/// A process's inbox, where it sleeps until woken ([`Ports::inbox`]).
pub type InboxListener = Listener<Service>;

/// Interactions the interaction service keeps for late joiners: a restarted
/// or newly started learner or planner replays the current episode from them
/// (the default step budget is 100, so an episode has at most 100).
pub const INTERACTION_HISTORY: usize = 128;

/// Longest sleep of a waiting process between looks at its inbox (its wake-up
/// event may be missed by a process that joined late): the bound on how
/// late a process notices a stop request or a late joiner.
pub const WAKE_TIMEOUT: Duration = Duration::from_millis(100);

/// The processes that receive messages, each with its own wake-up event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Inbox {
    /// The simulator (commands).
    Simulator,
    /// The learner (states, interactions).
    Learner,
    /// The planner (states, interactions, tables).
    Planner,
}

impl Inbox {
    fn suffix(self) -> &'static str {
        match self {
            Inbox::Simulator => "simulator",
            Inbox::Learner => "learner",
            Inbox::Planner => "planner",
        }
    }
}

/// One process's view of one robot's services.
#[derive(Debug)]
pub struct Ports {
    node: Node<Service>,
    names: ServiceNames,
}

fn service_name(name: &str) -> Result<ServiceName> {
    ServiceName::new(name).map_err(|source| Error::InvalidName {
        name: name.to_owned(),
        source,
    })
}

fn with_pipeline_capacities<P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend>(
    builder: PublishSubscribeBuilder<P, H, Service>,
    topic: Topic,
) -> PublishSubscribeBuilder<P, H, Service> {
    let (history, buffer) = match topic {
        Topic::Interaction => (INTERACTION_HISTORY, INTERACTION_HISTORY),
        _ => (capacity::HISTORY_SIZE, capacity::SUBSCRIBER_BUFFER_SIZE),
    };
    builder
        .max_publishers(capacity::MAX_PUBLISHERS)
        .max_subscribers(capacity::MAX_SUBSCRIBERS)
        .subscriber_max_buffer_size(buffer)
        .subscriber_max_borrowed_samples(capacity::SUBSCRIBER_MAX_BORROWED_SAMPLES)
        .history_size(history)
}

/// The iceoryx2 configuration of `namespace`'s domain: iceoryx2's defaults
/// with every file it creates prefixed by the namespace's [`domain_prefix`]
/// (iceoryx2's own way to separate domains, its `domains` example), so
/// namespaces share nothing.
pub fn domain_config(namespace: &str) -> Result<Config> {
    let mut config = Config::global_config().clone();
    let prefix = domain_prefix(namespace);
    config.global.prefix =
        FileName::new(prefix.as_bytes()).map_err(|source| Error::InvalidNamespace {
            namespace: namespace.to_owned(),
            source,
        })?;
    Ok(config)
}

/// The file prefix of `namespace`'s domain: `cl` and the namespace's
/// 64-bit FNV-1a hash. A hash, not the name: iceoryx2's event sockets are
/// files whose whole path must fit a Unix socket address (108 bytes), and
/// a test's or a fleet's namespace (with its pid and robot) can be long.
pub fn domain_prefix(namespace: &str) -> String {
    let hash = namespace.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    });
    format!("cl{hash:016x}_")
}

/// Removes what processes of `config`'s domain that died without cleaning
/// up left in shared memory (their nodes and ports), so their slots are free
/// again. Returns how many dead nodes were cleaned up.
pub fn clean_up_dead_nodes(config: &Config) -> Result<usize> {
    let mut cleaned = 0;
    Node::<Service>::list(config, |state| {
        if let NodeState::Dead(view) = state
            && view.try_remove_stale_resources().is_ok()
        {
            cleaned += 1;
        }
        CallbackProgression::Continue
    })
    .map_err(Error::NodeList)?;
    Ok(cleaned)
}

/// [`clean_up_dead_nodes`] of `namespace`'s domain: for whoever ends a run
/// in it (a domain's nodes are swept only by its own processes, so a
/// process killed with no successor leaves its shared memory until then).
pub fn clean_up_domain(namespace: &str) -> Result<usize> {
    clean_up_dead_nodes(&domain_config(namespace)?)
}

impl Ports {
    /// A node for `names`' robot. It catches SIGTERM and SIGINT, so that a
    /// process asked to stop leaves its loop and drops its ports cleanly
    /// ([`Ports::stop_requested`]).
    pub fn new(names: ServiceNames) -> Result<Self> {
        // iceoryx2 warns at Info level that it runs without a config file;
        // only errors are worth a process log line.
        set_log_level_from_env_or(LogLevel::Error);
        let config = domain_config(names.namespace())?;
        // A predecessor killed with SIGKILL left its resources behind.
        let cleaned = clean_up_dead_nodes(&config)?;
        if cleaned > 0 {
            tracing::info!("cleaned up {cleaned} dead iceoryx2 node(s)");
        }
        let node = NodeBuilder::new()
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<Service>()
            .map_err(Error::NodeCreation)?;
        Ok(Self { node, names })
    }

    /// Whether the process was asked to stop (SIGTERM or SIGINT).
    pub fn stop_requested(&self) -> bool {
        self.node.wait(Duration::ZERO).is_err()
    }

    /// The iceoryx2 node.
    pub(crate) fn node(&self) -> &Node<Service> {
        &self.node
    }

    /// The service names of this robot.
    pub fn names(&self) -> &ServiceNames {
        &self.names
    }

    /// `topic`'s service of fixed-size messages, opened with the pipeline's capacities.
    fn fixed_service<T: Debug + ZeroCopySend>(
        &self,
        topic: Topic,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Service, T, ()>>
    {
        let name = service_name(&self.names.topic(topic))?;
        with_pipeline_capacities(
            self.node.service_builder(&name).publish_subscribe::<T>(),
            topic,
        )
        .open_or_create()
        .map_err(|e| Error::service(topic.suffix(), e))
    }

    /// A publisher of `topic`'s fixed-size messages.
    pub fn publisher<T: Debug + ZeroCopySend>(&self, topic: Topic) -> Result<FixedPublisher<T>> {
        self.fixed_service::<T>(topic)?
            .publisher_builder()
            .max_loaned_samples(capacity::PUBLISHER_MAX_LOANED_SAMPLES)
            .create()
            .map_err(Error::port(format!("{} publisher", topic.suffix())))
    }

    /// A subscriber of `topic`'s fixed-size messages.
    pub fn subscriber<T: Debug + ZeroCopySend>(&self, topic: Topic) -> Result<FixedSubscriber<T>> {
        self.fixed_service::<T>(topic)?
            .subscriber_builder()
            .create()
            .map_err(Error::port(format!("{} subscriber", topic.suffix())))
    }

    fn table_service(
        &self,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<
            Service,
            [GaitPrediction],
            PredictionTableHeader,
        >,
    > {
        let name = service_name(&self.names.topic(Topic::PredictionTable))?;
        with_pipeline_capacities(
            self.node
                .service_builder(&name)
                .publish_subscribe::<[GaitPrediction]>()
                .user_header::<PredictionTableHeader>(),
            Topic::PredictionTable,
        )
        .open_or_create()
        .map_err(|e| Error::service(Topic::PredictionTable.suffix(), e))
    }

    /// A publisher of prediction tables of `gaits` entries.
    pub fn table_publisher(&self, gaits: usize) -> Result<TablePublisher> {
        self.table_service()?
            .publisher_builder()
            .initial_max_slice_len(gaits.max(1))
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .max_loaned_samples(capacity::PUBLISHER_MAX_LOANED_SAMPLES)
            .create()
            .map_err(Error::port("prediction table publisher"))
    }

    /// A subscriber of prediction tables.
    pub fn table_subscriber(&self) -> Result<TableSubscriber> {
        self.table_service()?
            .subscriber_builder()
            .create()
            .map_err(Error::port("prediction table subscriber"))
    }

    fn weights_service(
        &self,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<
            Service,
            [f64],
            ipc_types::MixtureWeightsHeader,
        >,
    > {
        let name = service_name(&self.names.topic(Topic::MixtureWeights))?;
        with_pipeline_capacities(
            self.node
                .service_builder(&name)
                .publish_subscribe::<[f64]>()
                .user_header::<ipc_types::MixtureWeightsHeader>(),
            Topic::MixtureWeights,
        )
        .open_or_create()
        .map_err(|e| Error::service(Topic::MixtureWeights.suffix(), e))
    }

    /// A mixture learner's publisher of mixture weights (the slice grows
    /// with the clusters).
    pub fn weights_publisher(&self) -> Result<WeightsPublisher> {
        self.weights_service()?
            .publisher_builder()
            .initial_max_slice_len(capacity::MIXTURE_WEIGHTS_INITIAL)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .max_loaned_samples(capacity::PUBLISHER_MAX_LOANED_SAMPLES)
            .create()
            .map_err(Error::port("mixture weights publisher"))
    }

    /// A subscriber of mixture weights.
    pub fn weights_subscriber(&self) -> Result<WeightsSubscriber> {
        self.weights_service()?
            .subscriber_builder()
            .create()
            .map_err(Error::port("mixture weights subscriber"))
    }

    fn system_service(
        &self,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<
            Service,
            [u8],
            ipc_types::AdaptationSystemHeader,
        >,
    > {
        let name = service_name(&self.names.adaptation_system())?;
        self.node
            .service_builder(&name)
            .publish_subscribe::<[u8]>()
            .user_header::<ipc_types::AdaptationSystemHeader>()
            .max_publishers(capacity::MAX_PUBLISHERS)
            .max_subscribers(capacity::ADAPTATION_SYSTEM_MAX_SUBSCRIBERS)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(1)
            // The latest system, for a learner that joins later.
            .history_size(1)
            .open_or_create()
            .map_err(|e| Error::service("adaptation-system", e))
    }

    /// The archive's publisher of adaptation systems.
    pub fn system_publisher(&self) -> Result<SystemPublisher> {
        self.system_service()?
            .publisher_builder()
            .initial_max_slice_len(capacity::ADAPTATION_SYSTEM_INITIAL_BYTES)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .max_loaned_samples(1)
            .create()
            .map_err(Error::port("adaptation-system publisher"))
    }

    /// Publishes one adaptation system: its artifact bytes, its `version`
    /// and cluster count in the header, stamped now. The archive publishes
    /// what it makes; an uplink, what it receives from a remote archive.
    pub fn publish_system(
        publisher: &SystemPublisher,
        version: u64,
        clusters: u32,
        bytes: &[u8],
        sequence: u64,
    ) -> Result<()> {
        let byte_len =
            u32::try_from(bytes.len()).map_err(|_| Error::TooLarge { len: bytes.len() })?;
        let sample = publisher.loan_slice_uninit(bytes.len())?;
        let mut sample = sample.write_from_slice(bytes);
        let header = sample.user_header_mut();
        *header = ipc_types::AdaptationSystemHeader {
            header: MessageHeader::new(0, 0, 0, sequence),
            version,
            byte_len,
            clusters,
        };
        header.header.stamp_now();
        sample.send()?;
        Ok(())
    }

    /// A subscriber of adaptation systems.
    pub fn system_subscriber(&self) -> Result<SystemSubscriber> {
        self.system_service()?
            .subscriber_builder()
            .create()
            .map_err(Error::port("adaptation-system subscriber"))
    }

    /// Waits until `topic` (a fixed-size message service) has at least
    /// `count` subscribers: messages sent before a subscriber exists are not
    /// for it, so a sender starts once its receivers are up.
    pub fn wait_for_subscribers<T: Debug + ZeroCopySend>(
        &self,
        topic: Topic,
        count: usize,
        timeout: Duration,
    ) -> Result<()> {
        let service = self.fixed_service::<T>(topic)?;
        wait_for(
            &format!("{count} subscribers of {}", topic.suffix()),
            timeout,
            || service.dynamic_config().number_of_subscribers() >= count,
        )
    }

    /// [`Ports::wait_for_subscribers`] for the prediction table.
    pub fn wait_for_table_subscribers(&self, count: usize, timeout: Duration) -> Result<()> {
        let service = self.table_service()?;
        wait_for(
            &format!("{count} subscribers of the prediction table"),
            timeout,
            || service.dynamic_config().number_of_subscribers() >= count,
        )
    }

    fn wake_service(
        &self,
        inbox: Inbox,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<Service>> {
        let name = service_name(&format!(
            "{}/wake/{}",
            self.names.topic(Topic::Health).trim_end_matches("/health"),
            inbox.suffix()
        ))?;
        self.node
            .service_builder(&name)
            .event()
            .open_or_create()
            .map_err(|e| Error::service(format!("{} wake-up", inbox.suffix()), e))
    }

    /// The notifier that wakes `inbox`'s process.
    pub fn waker(&self, inbox: Inbox) -> Result<Waker> {
        self.wake_service(inbox)?
            .notifier_builder()
            .create()
            .map_err(Error::port(format!("{} wake-up notifier", inbox.suffix())))
    }

    /// This process's wake-up listener.
    pub fn inbox(&self, inbox: Inbox) -> Result<InboxListener> {
        self.wake_service(inbox)?
            .listener_builder()
            .create()
            .map_err(Error::port(format!("{} wake-up listener", inbox.suffix())))
    }
}

/// A process's heartbeat on the health service: where it has caught up to
/// (a supervisor swapping it waits for the new one's to reach the robot's
/// step).
pub struct Heartbeat {
    publisher: FixedPublisher<Health>,
    role: ProcessRole,
    pid: u32,
    robot: u32,
    sequence: u64,
}

impl std::fmt::Debug for Heartbeat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Heartbeat")
            .field("role", &self.role)
            .field("sequence", &self.sequence)
            .finish_non_exhaustive()
    }
}

impl Heartbeat {
    /// The heartbeat of this process, in `role`.
    pub fn new(ports: &Ports, role: ProcessRole) -> Result<Self> {
        Ok(Self {
            publisher: ports.publisher::<Health>(Topic::Health)?,
            role,
            pid: std::process::id(),
            robot: ports.names().robot_id(),
            sequence: 0,
        })
    }

    /// Says the process is running and done with `step` of `episode`.
    pub fn beat(&mut self, episode: u64, step: u32) -> Result<()> {
        let mut m = self.publisher.loan_uninit()?.write_payload(Health::new(
            MessageHeader::new(self.robot, episode, step, self.sequence),
            self.pid,
            self.role,
            ProcessState::Running,
            step,
        ));
        self.sequence += 1;
        m.payload_mut().header.stamp_now();
        m.send()?;
        Ok(())
    }

    /// The publisher, for [`connect_late_joiners`].
    pub fn publisher(&self) -> &FixedPublisher<Health> {
        &self.publisher
    }
}

/// Wakes the next process of the loop and offers it the CPU: if it shares
/// this process's CPU the scheduler usually runs it now instead of when this
/// process next sleeps (a yield is a hint, not a hand-off, but it more than
/// halved a same-CPU hop's median; see `docs/measurements.md`); if it does
/// not, the yield returns at once.
pub fn hand_over(next: &Notifier<Service>) -> Result<()> {
    next.notify()?;
    std::thread::yield_now();
    Ok(())
}

/// Sleeps on `listener` until a notification or `timeout`; drains every
/// pending notification so the next wait sleeps again. Returns whether it was
/// woken (false: the timeout passed, the process is idle). A signal (SIGTERM,
/// SIGINT) ends the sleep early and is not an error: the caller's loop then
/// sees [`Ports::stop_requested`].
pub fn sleep_until_woken(listener: &Listener<Service>, timeout: Duration) -> Result<bool> {
    match listener.timed_wait(|_| {}, timeout) {
        Ok(n) => Ok(n > 0),
        Err(ListenerWaitError::InterruptSignal) => Ok(false),
        Err(e) => Err(e.into()),
    }
}

/// Like [`sleep_until_woken`], but the timeout is kept to the microsecond:
/// the listener's own timed wait rounds it up to the kernel's tick (see
/// `docs/measurements.md`), too coarse for sleeping until just before a
/// message is due. Polls the listener's file descriptor with `ppoll` (Linux;
/// elsewhere it falls back to [`sleep_until_woken`]) and drains what woke
/// it. Returns whether it was woken.
pub fn sleep_precisely_until_woken(
    listener: &Listener<Service>,
    timeout: Duration,
) -> Result<bool> {
    #[cfg(target_os = "linux")]
    {
        use iceoryx2_bb_posix::file_descriptor::FileDescriptorBased;
        // SAFETY: the descriptor belongs to `listener`, which outlives the
        // call; ppoll only reads it and writes `revents`.
        let fd = unsafe { listener.file_descriptor().native_handle() };
        let mut pollfd = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: libc::time_t::try_from(timeout.as_secs()).unwrap_or(libc::time_t::MAX),
            tv_nsec: libc::c_long::from(timeout.subsec_nanos() as i32),
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask.
        let ready = unsafe { libc::ppoll(&mut pollfd, 1, &ts, std::ptr::null()) };
        if ready <= 0 {
            // Timed out, or a signal (the caller's loop checks for a stop).
            return Ok(false);
        }
        listener.try_wait(|_| {})?;
        Ok(true)
    }
    #[cfg(not(target_os = "linux"))]
    sleep_until_woken(listener, timeout)
}

/// Waits until `ready()` holds, checking every millisecond, for at most
/// `timeout`; `what` names the wait in the error.
pub fn wait_for(what: &str, timeout: Duration, mut ready: impl FnMut() -> bool) -> Result<()> {
    let start = Instant::now();
    while !ready() {
        if start.elapsed() > timeout {
            return Err(Error::Timeout {
                what: what.to_owned(),
                timeout,
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(())
}

/// Per-step timestamps (CLOCK_MONOTONIC ns, comparable across processes) a
/// process keeps in memory and writes as CSV when it stops, for the
/// supervisor to join into per-hop latencies.
#[derive(Debug, Default)]
pub struct TimingLog {
    rows: Vec<[u64; 4]>,
}

impl TimingLog {
    /// Records (episode, step, t1, t2).
    pub fn record(&mut self, episode: u64, step: u32, t1: u64, t2: u64) {
        self.rows.push([episode, u64::from(step), t1, t2]);
    }

    /// Writes `episode,step,<names>` rows to `path`.
    pub fn write(&self, path: &std::path::Path, names: [&str; 2]) -> Result<()> {
        use std::io::Write;
        let write = || -> std::io::Result<()> {
            let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
            writeln!(out, "episode,step,{},{}", names[0], names[1])?;
            for [e, s, a, b] in &self.rows {
                writeln!(out, "{e},{s},{a},{b}")?;
            }
            out.flush()
        };
        write().map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })
    }
}
