//! The baseline: each message encoded with postcard, length-prefixed, written
//! to a Unix-domain stream socket, read and decoded by the receiver, which
//! either spins on a non-blocking socket or blocks in `read`.

use crate::cases::{
    CaseSpec, FixedMessage, MessageKind, Sent, Wake, bench_header, gait_prediction,
};
use crate::control::{
    CaseOutcome, ControlChannel, Frame, FrameReader, ToReceiver, ToSender, encode_frame,
};
use crate::iox::{FIRST_MESSAGE_TIMEOUT, IDLE_TIMEOUT};
use crate::pacing::Pacer;
use anyhow::{Context, Result, bail};
use ipc_types::{
    Command, GaitPrediction, Health, Interaction, PredictionTableHeader, RobotState,
    monotonic_now_ns,
};
use serde::{Deserialize, Serialize};
use std::io::{ErrorKind, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::time::{Duration, Instant};

/// How long the sender waits for the receiver to connect.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);

/// The prediction table on the wire, as the sender encodes it (borrowing the
/// learner's entries).
#[derive(Serialize)]
struct TableOut<'a> {
    header: PredictionTableHeader,
    entries: &'a [GaitPrediction],
}

/// The prediction table on the wire, as the receiver decodes it.
#[derive(Deserialize)]
struct TableIn {
    header: PredictionTableHeader,
    entries: Vec<GaitPrediction>,
}

/// Binds the case's socket, starts the receiver, accepts its connection,
/// then sends `spec.messages` messages `pace` apart. Returns what it sent.
pub fn send_case(spec: &CaseSpec, pace: Duration, control: &mut ControlChannel) -> Result<Sent> {
    let path = Path::new(&spec.socket_path);
    let _ = std::fs::remove_file(path);
    let listener =
        UnixListener::bind(path).with_context(|| format!("cannot bind {}", path.display()))?;
    control.send(&ToReceiver::Start(spec.clone()))?;
    let mut stream = accept_within(&listener, CONNECT_TIMEOUT)?;
    match control.receive::<ToSender>()? {
        ToSender::Ready => {}
        ToSender::Failed(why) => bail!("receiver could not start {}: {why}", spec.kind),
        ToSender::Done(_) | ToSender::Scheduled(_) => bail!("receiver out of step"),
    }
    let _ = std::fs::remove_file(path);

    let mut frame = Vec::new();
    let mut pacer = Pacer::new(pace);
    let mut sent = Sent::default();
    let s = &mut stream;
    let f = &mut frame;
    match spec.kind {
        MessageKind::RobotState => send_fixed::<RobotState>(spec, s, f, pacer, &mut sent)?,
        MessageKind::Interaction => send_fixed::<Interaction>(spec, s, f, pacer, &mut sent)?,
        MessageKind::Command => send_fixed::<Command>(spec, s, f, pacer, &mut sent)?,
        MessageKind::Health => send_fixed::<Health>(spec, s, f, pacer, &mut sent)?,
        MessageKind::PredictionTable { gaits } => {
            let mut entries = Vec::with_capacity(gaits as usize);
            for sequence in 0..spec.messages {
                pacer.wait();
                entries.clear();
                entries.extend((0..gaits as usize).map(|gait| gait_prediction(gait, sequence)));
                let mut header = PredictionTableHeader {
                    header: bench_header(sequence),
                    gait_count: gaits,
                    mixture_weight_count: 1,
                    system_version: 0,
                    variance: ipc_types::TableVariance::Model as u32,
                    reserved: 0,
                };
                // Stamped when the table is complete, as over iceoryx2:
                // encoding and copying are the baseline's cost.
                header.header.stamp_now();
                let table = TableOut {
                    header,
                    entries: &entries,
                };
                encode_frame(&table, f)?;
                s.write_all(f)?;
                sent.add(f.len());
            }
        }
    }
    Ok(sent)
}

fn send_fixed<T: FixedMessage>(
    spec: &CaseSpec,
    stream: &mut UnixStream,
    frame: &mut Vec<u8>,
    mut pacer: Pacer,
    sent: &mut Sent,
) -> Result<()> {
    for sequence in 0..spec.messages {
        pacer.wait();
        let mut message = T::sample(bench_header(sequence));
        message.header_mut().stamp_now();
        encode_frame(&message, frame)?;
        stream.write_all(frame)?;
        sent.add(frame.len());
    }
    Ok(())
}

fn accept_within(listener: &UnixListener, timeout: Duration) -> Result<UnixStream> {
    listener.set_nonblocking(true)?;
    let deadline = Instant::now() + timeout;
    loop {
        match listener.accept() {
            Ok((stream, _)) => {
                stream.set_nonblocking(false)?;
                return Ok(stream);
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock && Instant::now() < deadline => {
                std::thread::sleep(Duration::from_millis(1));
            }
            Err(e) => return Err(e).context("the receiver did not connect"),
        }
    }
}

/// Connects to the case's socket, says ready, receives until every message
/// arrived, the sender closed, or none came for [`IDLE_TIMEOUT`] (polling)
/// or a blocking read waited [`FIRST_MESSAGE_TIMEOUT`].
pub fn receive_case(spec: &CaseSpec, control: &mut ControlChannel) -> Result<CaseOutcome> {
    let mut stream = UnixStream::connect(&spec.socket_path)
        .with_context(|| format!("cannot connect to {}", spec.socket_path))?;
    let spin = spec.wake == Wake::Polling;
    if spin {
        stream.set_nonblocking(true)?;
    } else {
        // The first read may wait for a sender starved by a loaded machine.
        stream.set_read_timeout(Some(FIRST_MESSAGE_TIMEOUT))?;
    }
    control.send(&ToSender::Ready)?;

    let expected = spec.expected();
    let mut outcome = CaseOutcome {
        latencies: Vec::with_capacity(spec.messages as usize),
        invalid: 0,
    };
    let mut reader = FrameReader::default();
    while (outcome.latencies.len() as u64) < spec.messages {
        if reader.next_frame(&mut stream, spin, IDLE_TIMEOUT)? != Frame::Ready {
            break;
        }
        let bytes = reader.frame();
        let (sequence, latency, valid) = match spec.kind {
            MessageKind::RobotState => decode_fixed::<RobotState>(bytes, &expected)?,
            MessageKind::Interaction => decode_fixed::<Interaction>(bytes, &expected)?,
            MessageKind::Command => decode_fixed::<Command>(bytes, &expected)?,
            MessageKind::Health => decode_fixed::<Health>(bytes, &expected)?,
            MessageKind::PredictionTable { .. } => {
                let table: TableIn = postcard::from_bytes(bytes).context("malformed table")?;
                let now = monotonic_now_ns();
                let valid = table.header.validate(&table.entries, &expected).is_ok();
                let header = table.header.header;
                (header.sequence, header.age_ns(now), valid)
            }
        };
        outcome.latencies.push((sequence, latency));
        outcome.invalid += u64::from(!valid);
    }
    Ok(outcome)
}

fn decode_fixed<T: FixedMessage>(
    bytes: &[u8],
    expected: &ipc_types::Expected,
) -> Result<(u64, u64, bool)> {
    let message: T = postcard::from_bytes(bytes).context("malformed message")?;
    let now = monotonic_now_ns();
    let header = message.header();
    Ok((
        header.sequence,
        header.age_ns(now),
        message.check(expected).is_ok(),
    ))
}
