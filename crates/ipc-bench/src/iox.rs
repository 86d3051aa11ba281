//! The iceoryx2 side: publish-subscribe with loaned samples written in place,
//! the receiver polling `receive()` or woken by an iceoryx2 event.

use crate::cases::{
    CaseSpec, FixedMessage, MessageKind, Sent, Wake, bench_header, gait_prediction,
};
use crate::control::{CaseOutcome, ControlChannel, ToReceiver, ToSender};
use crate::pacing::Pacer;
use anyhow::{Context, Result, bail};
use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::Builder as PublishSubscribeBuilder;
use ipc_types::{
    Command, GaitPrediction, Health, Interaction, PredictionTableHeader, RobotState, ServiceNames,
    capacity, monotonic_now_ns,
};
use std::fmt::Debug;
use std::time::{Duration, Instant};

/// The receiver gives up a case after this long without a message.
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(2);
/// ... and after this long before the first: a sender starved by a loaded
/// machine must not make a case look lost. (The "0 of 15 tables" once
/// blamed on a starved sender was the sender's publisher dropped before the
/// receiver had mapped its segment: see [`send_case`].)
pub const FIRST_MESSAGE_TIMEOUT: Duration = Duration::from_secs(10);

/// How long the receiver waits without a message, having received `n`.
fn idle_limit(n: usize) -> Duration {
    if n == 0 {
        FIRST_MESSAGE_TIMEOUT
    } else {
        IDLE_TIMEOUT
    }
}
/// Longest single sleep of an event-woken receiver (it re-checks its idle
/// timeout after each).
const WAKE_TIMEOUT: Duration = Duration::from_millis(100);

/// A node for one side of the benchmark; it installs no signal handlers (the
/// caller's process owns those).
pub fn create_node() -> Result<Node<ipc::Service>> {
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .context("cannot create an iceoryx2 node")
}

fn service_name(name: &str) -> Result<ServiceName> {
    ServiceName::new(name).with_context(|| format!("invalid service name {name:?}"))
}

/// Bytes a benchmark subscriber's queue may hold.
const BENCH_QUEUE_BYTES: usize = 32 << 20;

/// Queue depth of a benchmark subscriber for `kind`: deeper than the live
/// pipeline's ([`capacity::SUBSCRIBER_BUFFER_SIZE`], one message per control
/// step), since the benchmark sends every few microseconds and a receiver
/// descheduled for a while must see its backlog as latency, not lose it to
/// the safe overflow.
fn bench_queue_depth(kind: MessageKind) -> usize {
    (BENCH_QUEUE_BYTES / kind.shared_memory_bytes()).clamp(16, 512)
}

/// The service settings, the same on both sides (iceoryx2 refuses to open a
/// service created with different ones): the pipeline's capacities but for
/// the queue depth. The sender creates each service and the receiver opens
/// it, so a receiver can never end up alone on a second instance.
fn with_bench_capacities<P: Debug + IceoryxSend + ?Sized, H: Debug + ZeroCopySend>(
    builder: PublishSubscribeBuilder<P, H, ipc::Service>,
    kind: MessageKind,
) -> PublishSubscribeBuilder<P, H, ipc::Service> {
    builder
        .max_publishers(capacity::MAX_PUBLISHERS)
        .max_subscribers(capacity::MAX_SUBSCRIBERS)
        .subscriber_max_buffer_size(bench_queue_depth(kind))
        .subscriber_max_borrowed_samples(capacity::SUBSCRIBER_MAX_BORROWED_SAMPLES)
        .history_size(capacity::HISTORY_SIZE)
}

fn names(spec: &CaseSpec) -> ServiceNames {
    ServiceNames::new(&spec.namespace, crate::cases::BENCH_ROBOT)
}

fn notifier(node: &Node<ipc::Service>, spec: &CaseSpec) -> Result<Option<Notifier<ipc::Service>>> {
    if spec.wake == Wake::Polling {
        return Ok(None);
    }
    let name = service_name(&names(spec).wake(spec.kind.topic()))?;
    let event = node
        .service_builder(&name)
        .event()
        .create()
        .context("cannot create the wake-up event service")?;
    Ok(Some(event.notifier_builder().create()?))
}

fn listener(node: &Node<ipc::Service>, spec: &CaseSpec) -> Result<Option<Listener<ipc::Service>>> {
    if spec.wake == Wake::Polling {
        return Ok(None);
    }
    let name = service_name(&names(spec).wake(spec.kind.topic()))?;
    let event = node
        .service_builder(&name)
        .event()
        .open()
        .context("cannot open the wake-up event service")?;
    Ok(Some(event.listener_builder().create()?))
}

/// Bytes of one sample in shared memory, as the sender wrote it: from the
/// start of iceoryx2's own header, through the user header, to the end of
/// the payload (padding between them included: it is in the sample too).
fn sample_bytes<H, U, P: ?Sized>(header: &H, _user_header: &U, payload: &P) -> usize {
    let start = std::ptr::from_ref(header).addr();
    let end = std::ptr::from_ref(payload).cast::<u8>().addr() + size_of_val(payload);
    end - start
}

/// Starts the receiver on `spec`, waits until it is ready, sends
/// `spec.messages` messages `pace` apart, then waits for the receiver's
/// outcome with its ports still open. Returns what it sent and what the
/// receiver saw.
///
/// The ports must outlive the receiver's reading: a subscriber maps a
/// dynamic data segment (the tables' publisher, `PowerOfTwo`) only when it
/// receives the first sample from it, and the segment is unlinked when the
/// publisher is dropped. A receiver that had not received yet when the last
/// table was sent (descheduled for a few milliseconds: 15 tables of 753 gaits
/// take 1.1 ms to send) could then not map it, and iceoryx2 discards every
/// sample ("Lost chunk", a warning the receiver does not print).
pub fn send_case(
    node: &Node<ipc::Service>,
    spec: &CaseSpec,
    pace: Duration,
    control: &mut ControlChannel,
) -> Result<(Sent, CaseOutcome)> {
    match spec.kind {
        MessageKind::RobotState => send_fixed::<RobotState>(node, spec, pace, control),
        MessageKind::Interaction => send_fixed::<Interaction>(node, spec, pace, control),
        MessageKind::Command => send_fixed::<Command>(node, spec, pace, control),
        MessageKind::Health => send_fixed::<Health>(node, spec, pace, control),
        MessageKind::PredictionTable { gaits } => send_table(node, spec, gaits, pace, control),
    }
}

fn start_receiver(spec: &CaseSpec, control: &mut ControlChannel) -> Result<()> {
    control.send(&ToReceiver::Start(spec.clone()))?;
    match control.receive::<ToSender>()? {
        ToSender::Ready => Ok(()),
        ToSender::Failed(why) => bail!("receiver could not start {}: {why}", spec.kind),
        ToSender::Done(_) | ToSender::Scheduled(_) => bail!("receiver out of step"),
    }
}

fn send_fixed<T: FixedMessage>(
    node: &Node<ipc::Service>,
    spec: &CaseSpec,
    pace: Duration,
    control: &mut ControlChannel,
) -> Result<(Sent, CaseOutcome)> {
    let name = service_name(&names(spec).topic(spec.kind.topic()))?;
    let service = with_bench_capacities(
        node.service_builder(&name).publish_subscribe::<T>(),
        spec.kind,
    )
    .create()
    .with_context(|| format!("cannot create the {} service", spec.kind))?;
    let publisher = service
        .publisher_builder()
        .max_loaned_samples(capacity::PUBLISHER_MAX_LOANED_SAMPLES)
        .create()?;
    let notifier = notifier(node, spec)?;
    start_receiver(spec, control)?;
    // Connect to the receiver's ports now, not on the first send.
    publisher.update_connections()?;
    if let Some(notifier) = &notifier {
        notifier.update_connections()?;
    }

    let mut pacer = Pacer::new(pace);
    let mut sent = Sent::default();
    for sequence in 0..spec.messages {
        pacer.wait();
        let sample = publisher.loan_uninit()?;
        let mut sample = sample.write_payload(T::sample(bench_header(sequence)));
        let bytes = sample_bytes(sample.header(), sample.user_header(), sample.payload());
        sample.payload_mut().header_mut().stamp_now();
        sample.send()?;
        if let Some(notifier) = &notifier {
            notifier.notify()?;
        }
        sent.add(bytes);
    }
    // The publisher and notifier are dropped only once the receiver is done
    // (see `send_case`).
    let outcome = control.receive_outcome()?;
    Ok((sent, outcome))
}

fn send_table(
    node: &Node<ipc::Service>,
    spec: &CaseSpec,
    gaits: u32,
    pace: Duration,
    control: &mut ControlChannel,
) -> Result<(Sent, CaseOutcome)> {
    let name = service_name(&names(spec).topic(spec.kind.topic()))?;
    let service = with_bench_capacities(
        node.service_builder(&name)
            .publish_subscribe::<[GaitPrediction]>()
            .user_header::<PredictionTableHeader>(),
        spec.kind,
    )
    .create()
    .context("cannot create the prediction table service")?;
    let publisher = service
        .publisher_builder()
        .initial_max_slice_len(gaits as usize)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .max_loaned_samples(capacity::PUBLISHER_MAX_LOANED_SAMPLES)
        .create()?;
    let notifier = notifier(node, spec)?;
    start_receiver(spec, control)?;
    // Connect to the receiver's ports now, not on the first send.
    publisher.update_connections()?;
    if let Some(notifier) = &notifier {
        notifier.update_connections()?;
    }

    let mut pacer = Pacer::new(pace);
    let mut sent = Sent::default();
    for sequence in 0..spec.messages {
        pacer.wait();
        // The learner writes its predictions straight into shared memory.
        let sample = publisher.loan_slice_uninit(gaits as usize)?;
        let mut sample = sample.write_from_fn(|gait| gait_prediction(gait, sequence));
        let table_header = sample.user_header_mut();
        *table_header = PredictionTableHeader {
            header: bench_header(sequence),
            gait_count: gaits,
            mixture_weight_count: 1,
            system_version: 0,
            variance: ipc_types::TableVariance::Model as u32,
            reserved: 0,
        };
        let bytes = sample_bytes(sample.header(), sample.user_header(), sample.payload());
        // Stamped last: the table is complete, handed to iceoryx2 now.
        sample.user_header_mut().header.stamp_now();
        sample.send()?;
        if let Some(notifier) = &notifier {
            notifier.notify()?;
        }
        sent.add(bytes);
    }
    // The publisher and notifier are dropped only once the receiver is done
    // (see `send_case`).
    let outcome = control.receive_outcome()?;
    Ok((sent, outcome))
}

/// How the receiver waits when its queue is empty.
struct Waiter {
    listener: Option<Listener<ipc::Service>>,
}

impl Waiter {
    fn wait(&self) -> Result<()> {
        match &self.listener {
            None => std::hint::spin_loop(),
            Some(listener) => {
                listener.timed_wait(|_| {}, WAKE_TIMEOUT)?;
            }
        }
        Ok(())
    }
}

/// Opens `spec`'s ports, says ready, receives until every message arrived
/// or none came for [`IDLE_TIMEOUT`].
pub fn receive_case(
    node: &Node<ipc::Service>,
    spec: &CaseSpec,
    control: &mut ControlChannel,
) -> Result<CaseOutcome> {
    match spec.kind {
        MessageKind::RobotState => receive_fixed::<RobotState>(node, spec, control),
        MessageKind::Interaction => receive_fixed::<Interaction>(node, spec, control),
        MessageKind::Command => receive_fixed::<Command>(node, spec, control),
        MessageKind::Health => receive_fixed::<Health>(node, spec, control),
        MessageKind::PredictionTable { .. } => receive_table(node, spec, control),
    }
}

fn receive_fixed<T: FixedMessage>(
    node: &Node<ipc::Service>,
    spec: &CaseSpec,
    control: &mut ControlChannel,
) -> Result<CaseOutcome> {
    let name = service_name(&names(spec).topic(spec.kind.topic()))?;
    let service = with_bench_capacities(
        node.service_builder(&name).publish_subscribe::<T>(),
        spec.kind,
    )
    .open()
    .with_context(|| format!("cannot open the {} service", spec.kind))?;
    let subscriber = service
        .subscriber_builder()
        .buffer_size(bench_queue_depth(spec.kind))
        .create()?;
    // Connects to the publisher; its data segment (dynamic, PowerOfTwo) is
    // mapped only on the first receive, so the sender keeps its publisher
    // until this receiver is done (see `send_case`).
    subscriber.update_connections()?;
    let waiter = Waiter {
        listener: listener(node, spec)?,
    };
    control.send(&ToSender::Ready)?;

    let expected = spec.expected();
    let mut outcome = CaseOutcome {
        latencies: Vec::with_capacity(spec.messages as usize),
        invalid: 0,
    };
    let mut last_arrival = Instant::now();
    while (outcome.latencies.len() as u64) < spec.messages {
        match subscriber.receive()? {
            Some(sample) => {
                // Held once copied out of shared memory, as the baseline's
                // receiver holds it once decoded.
                let message = std::hint::black_box(*sample.payload());
                let now = monotonic_now_ns();
                let header = message.header();
                outcome
                    .latencies
                    .push((header.sequence, header.age_ns(now)));
                if message.check(&expected).is_err() {
                    outcome.invalid += 1;
                }
                last_arrival = Instant::now();
            }
            None if last_arrival.elapsed() > idle_limit(outcome.latencies.len()) => {
                break;
            }
            None => waiter.wait()?,
        }
    }
    Ok(outcome)
}

/// The receiver's subscriber to `spec`'s prediction tables, connected.
fn table_subscriber(
    node: &Node<ipc::Service>,
    spec: &CaseSpec,
) -> Result<Subscriber<ipc::Service, [GaitPrediction], PredictionTableHeader>> {
    let name = service_name(&names(spec).topic(spec.kind.topic()))?;
    let service = with_bench_capacities(
        node.service_builder(&name)
            .publish_subscribe::<[GaitPrediction]>()
            .user_header::<PredictionTableHeader>(),
        spec.kind,
    )
    .open()
    .context("cannot open the prediction table service")?;
    let subscriber = service
        .subscriber_builder()
        .buffer_size(bench_queue_depth(spec.kind))
        .create()?;
    // Connects to the publisher; its data segment (dynamic, PowerOfTwo) is
    // mapped only on the first receive, so the sender keeps its publisher
    // until this receiver is done (see `send_case`).
    subscriber.update_connections()?;
    Ok(subscriber)
}

fn receive_table(
    node: &Node<ipc::Service>,
    spec: &CaseSpec,
    control: &mut ControlChannel,
) -> Result<CaseOutcome> {
    let subscriber = table_subscriber(node, spec)?;
    let waiter = Waiter {
        listener: listener(node, spec)?,
    };
    control.send(&ToSender::Ready)?;

    let expected = spec.expected();
    let mut outcome = CaseOutcome {
        latencies: Vec::with_capacity(spec.messages as usize),
        invalid: 0,
    };
    let mut table = TableCopy::default();
    let mut last_arrival = Instant::now();
    while (outcome.latencies.len() as u64) < spec.messages {
        match subscriber.receive()? {
            Some(sample) => {
                // Held once every entry is read, as the baseline's receiver
                // holds the table once it has decoded every entry.
                let table_header = *sample.user_header();
                table.read(sample.payload());
                let now = monotonic_now_ns();
                outcome.latencies.push((
                    table_header.header.sequence,
                    table_header.header.age_ns(now),
                ));
                // Checked after the stamp, as the baseline checks.
                if table_header.validate(sample.payload(), &expected).is_err() {
                    outcome.invalid += 1;
                }
                last_arrival = Instant::now();
            }
            None if last_arrival.elapsed() > idle_limit(outcome.latencies.len()) => {
                break;
            }
            None => waiter.wait()?,
        }
    }
    Ok(outcome)
}

/// What a receiver takes from a prediction table: every entry's fields,
/// copied out of shared memory into buffers reused from table to table (as
/// the planner copies the means and turns it plans with).
#[derive(Debug, Default)]
struct TableCopy {
    means: Vec<[f64; 2]>,
    variances: Vec<[f64; 2]>,
    turns: Vec<f64>,
}

impl TableCopy {
    /// Reads every entry of `entries`.
    fn read(&mut self, entries: &[GaitPrediction]) {
        self.means.clear();
        self.variances.clear();
        self.turns.clear();
        for e in entries {
            self.means.push([e.mean_dx, e.mean_dy]);
            self.variances.push([e.var_dx, e.var_dy]);
            self.turns.push(e.turn);
        }
        // The copies are used: the reads cannot be optimised away.
        std::hint::black_box((&self.means, &self.variances, &self.turns));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cases::Transport;

    /// The cause of the "lost 753-gait table case" (issue 26): a receiver
    /// that first receives after the sender has sent its last table must
    /// still get every one. Before the fix the sender dropped its publisher
    /// on return, the receiver could not map the unlinked segment and
    /// iceoryx2 discarded every table. The receiver here waits long past
    /// the 15 tables' millisecond of sending: a starved sender can only make
    /// the test pass without testing, never fail.
    #[test]
    fn a_receiver_that_reads_after_the_last_table_was_sent_gets_every_table() {
        let (a, b) = std::os::unix::net::UnixStream::pair().unwrap();
        let mut sender_control = ControlChannel::new(a).unwrap();
        let mut control = ControlChannel::new(b).unwrap();
        let spec = CaseSpec {
            kind: MessageKind::PredictionTable { gaits: 753 },
            transport: Transport::Iceoryx2,
            wake: Wake::Polling,
            messages: 15,
            namespace: format!("colearn-ipc-bench-late-{}", std::process::id()),
            socket_path: String::new(),
        };
        let sent_spec = spec.clone();
        let sender = std::thread::spawn(move || {
            let node = create_node().unwrap();
            send_case(
                &node,
                &sent_spec,
                Duration::from_micros(75),
                &mut sender_control,
            )
        });
        let node = create_node().unwrap();
        let ToReceiver::Start(started) = control.receive::<ToReceiver>().unwrap() else {
            panic!("no start");
        };
        assert_eq!(started.messages, spec.messages);
        let subscriber = table_subscriber(&node, &spec).unwrap();
        let _listener = listener(&node, &spec).unwrap();
        control.send(&ToSender::Ready).unwrap();
        std::thread::sleep(Duration::from_millis(500));
        let mut received = 0;
        while let Some(sample) = subscriber.receive().unwrap() {
            assert_eq!(sample.payload().len(), 753);
            received += 1;
        }
        control
            .send(&ToSender::Done(CaseOutcome::default()))
            .unwrap();
        let (sent, _) = sender.join().unwrap().unwrap();
        assert_eq!(received, 15, "{received} of 15 tables received ({sent:?})");
    }

    #[test]
    fn a_table_copy_holds_every_entry() {
        let entries: Vec<GaitPrediction> = (0..5).map(|g| gait_prediction(g, 3)).collect();
        let mut table = TableCopy::default();
        table.read(&entries);
        table.read(&entries[..3]);
        assert_eq!(table.means.len(), 3);
        for (i, e) in entries[..3].iter().enumerate() {
            assert_eq!(table.means[i], [e.mean_dx, e.mean_dy]);
            assert_eq!(table.variances[i], [e.var_dx, e.var_dy]);
            assert_eq!(table.turns[i], e.turn);
        }
    }

    #[test]
    fn sample_bytes_spans_header_to_payload_end() {
        #[repr(C)]
        struct Chunk {
            header: [u64; 5],
            user_header: u32,
            payload: [GaitPrediction; 3],
        }
        let c = Chunk {
            header: [0; 5],
            user_header: 0,
            payload: [gait_prediction(0, 0); 3],
        };
        assert_eq!(
            sample_bytes(&c.header, &c.user_header, &c.payload[..]),
            size_of::<Chunk>()
        );
    }
}
