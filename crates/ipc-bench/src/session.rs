//! One benchmark run: the run directory, the receiver (child process or
//! thread), and the cases in order.

use crate::cases::{CaseSpec, MessageKind, Sent, Transport, Wake};
use crate::control::{CaseOutcome, ControlChannel, ToReceiver, ToSender};
use crate::report::{BenchReport, CaseResult, ReceiverKind};
use crate::scheduling::{SchedulingGuard, requests};
use crate::{BenchConfig, iox, uds};
use anyhow::{Context, Result, bail};
use hdrhistogram::Histogram;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Set in the receiver child's environment to the control socket's path.
pub const RECEIVER_ENV: &str = "COLEARN_IPC_BENCH_RECEIVER";

/// How long the sender waits for the receiver to connect its control channel.
const RECEIVER_START_TIMEOUT: Duration = Duration::from_secs(30);

/// The run's socket directory, removed when the run ends.
struct RunDir(PathBuf);

impl Drop for RunDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

enum Receiver {
    Process(Child),
    Thread(std::thread::JoinHandle<Result<()>>),
}

pub fn run(config: &BenchConfig) -> Result<BenchReport> {
    if let Some(control_path) = std::env::var_os(RECEIVER_ENV) {
        let code = match serve_receiver(Path::new(&control_path)) {
            Ok(()) => 0,
            Err(e) => {
                // The receiver process ends here: the sender reads its exit
                // code, the log line says why.
                tracing::error!("ipc-bench receiver: {e:#}");
                1
            }
        };
        std::process::exit(code);
    }
    let started = Instant::now();
    let pid = std::process::id();
    let dir = RunDir(std::env::temp_dir().join(format!("colearn-ipc-bench-{pid}")));
    let _ = std::fs::remove_dir_all(&dir.0);
    std::fs::create_dir_all(&dir.0).context("cannot create the run directory")?;
    let control_path = dir.0.join("control.sock");
    let control_listener = UnixListener::bind(&control_path)
        .with_context(|| format!("cannot bind {}", control_path.display()))?;

    let mut receiver = start_receiver(config.receiver, &control_path)?;
    let result = accept_control(&control_listener, &mut receiver)
        .and_then(|control| run_cases(config, &dir.0, pid, control));
    let finished = finish_receiver(receiver);
    let (cases, scheduling) = result?;
    finished?;
    Ok(BenchReport {
        cases,
        scheduling,
        kinds: config.kinds(),
        receiver: config.receiver,
        cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
        elapsed: started.elapsed(),
    })
}

fn start_receiver(kind: ReceiverKind, control_path: &Path) -> Result<Receiver> {
    match kind {
        ReceiverKind::Process => {
            let exe = std::env::current_exe().context("cannot find the current executable")?;
            let child = Command::new(exe)
                .args(std::env::args_os().skip(1))
                .env(RECEIVER_ENV, control_path)
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::inherit())
                .spawn()
                .context("cannot start the receiver process")?;
            Ok(Receiver::Process(child))
        }
        ReceiverKind::Thread => {
            let path = control_path.to_owned();
            let handle = std::thread::Builder::new()
                .name("ipc-bench-receiver".into())
                .spawn(move || serve_receiver(&path))
                .context("cannot start the receiver thread")?;
            Ok(Receiver::Thread(handle))
        }
    }
}

fn accept_control(listener: &UnixListener, receiver: &mut Receiver) -> Result<ControlChannel> {
    listener.set_nonblocking(true)?;
    let deadline = Instant::now() + RECEIVER_START_TIMEOUT;
    loop {
        match listener.accept() {
            Ok((stream, _)) => return ControlChannel::new(stream),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
            Err(e) => return Err(e).context("control channel accept failed"),
        }
        let gone = match receiver {
            Receiver::Process(child) => child.try_wait()?.is_some(),
            Receiver::Thread(handle) => handle.is_finished(),
        };
        if gone {
            bail!("the receiver exited before connecting");
        }
        if Instant::now() > deadline {
            bail!("the receiver did not connect within {RECEIVER_START_TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn finish_receiver(receiver: Receiver) -> Result<()> {
    match receiver {
        Receiver::Process(mut child) => {
            // It exits on Finish or when the control channel closes; give it
            // a moment, then make sure.
            let deadline = Instant::now() + Duration::from_secs(5);
            while child.try_wait()?.is_none() {
                if Instant::now() > deadline {
                    let _ = child.kill();
                    let _ = child.wait();
                    bail!("the receiver process did not exit");
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            Ok(())
        }
        Receiver::Thread(handle) => handle
            .join()
            .map_err(|_| anyhow::anyhow!("the receiver thread panicked"))?,
    }
}

fn run_cases(
    config: &BenchConfig,
    dir: &Path,
    pid: u32,
    mut control: ControlChannel,
) -> Result<(Vec<CaseResult>, String)> {
    let (sender_request, receiver_request) =
        requests(config.pin_cpus, config.raise_priority, config.realtime);
    control.send(&ToReceiver::Schedule(receiver_request))?;
    let receiver_granted = match control.receive::<ToSender>()? {
        ToSender::Scheduled(granted) => granted,
        _ => bail!("receiver out of step"),
    };
    let sender_guard = SchedulingGuard::apply(sender_request);
    let scheduling = format!(
        "sender {}; receiver {}",
        sender_guard.granted, receiver_granted
    );
    let node = iox::create_node()?;
    let _slack = crate::pacing::TimerSlack::fine();
    let mut results = Vec::new();
    let mut index = 0;
    for kind in config.kinds() {
        let samples = match kind {
            MessageKind::PredictionTable { .. } => config.table_samples,
            _ => config.samples,
        };
        for wake in [Wake::Polling, Wake::Event] {
            for transport in [Transport::Iceoryx2, Transport::UnixSocketPostcard] {
                index += 1;
                let spec = CaseSpec {
                    kind,
                    transport,
                    wake,
                    messages: (config.warmup + samples) as u64,
                    namespace: format!("colearn-ipc-bench-{pid}-{index}"),
                    socket_path: dir.join(format!("case-{index}.sock")).display().to_string(),
                };
                let pace = spec.pace(config.pace);
                // Over iceoryx2 the sender waits for the outcome itself, its
                // ports still open (see `iox::send_case`); a socket's bytes
                // outlive the sender's end.
                let (sent, outcome) = match transport {
                    Transport::Iceoryx2 => iox::send_case(&node, &spec, pace, &mut control),
                    Transport::UnixSocketPostcard => uds::send_case(&spec, pace, &mut control)
                        .and_then(|sent| control.receive_outcome().map(|outcome| (sent, outcome))),
                }
                .with_context(|| format!("{kind} over {transport}, {wake}"))?;
                results.push(summarise(&spec, &sent, config.warmup as u64, &outcome)?);
            }
        }
    }
    control.send(&ToReceiver::Finish)?;
    Ok((results, scheduling))
}

fn summarise(
    spec: &CaseSpec,
    sent: &Sent,
    warmup: u64,
    outcome: &CaseOutcome,
) -> Result<CaseResult> {
    let mut histogram = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)
        .context("cannot create a histogram")?;
    for &(sequence, latency_ns) in &outcome.latencies {
        if sequence >= warmup {
            histogram.saturating_record(latency_ns.max(1));
        }
    }
    let us = |ns: u64| {
        if histogram.is_empty() {
            f64::NAN
        } else {
            ns as f64 / 1000.0
        }
    };
    Ok(CaseResult {
        kind: spec.kind,
        transport: spec.transport,
        wake: spec.wake,
        bytes: sent.bytes_per_message(),
        sent: sent.messages,
        received: outcome.latencies.len() as u64,
        recorded: histogram.len(),
        invalid: outcome.invalid,
        p50_us: us(histogram.value_at_quantile(0.50)),
        p99_us: us(histogram.value_at_quantile(0.99)),
        max_us: us(histogram.max()),
    })
}

/// The receiver's side of a run: one case per `Start`, until `Finish`.
fn serve_receiver(control_path: &Path) -> Result<()> {
    // The parent already printed iceoryx2's start-up notices; failures come
    // back over the control channel.
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let stream = UnixStream::connect(control_path)
        .with_context(|| format!("cannot connect to {}", control_path.display()))?;
    let mut control = ControlChannel::new(stream)?;
    let node = iox::create_node()?;
    let mut _scheduling = None;
    loop {
        let spec = match control.receive::<ToReceiver>()? {
            ToReceiver::Start(spec) => spec,
            ToReceiver::Schedule(request) => {
                let guard = SchedulingGuard::apply(request);
                control.send(&ToSender::Scheduled(guard.granted.clone()))?;
                _scheduling = Some(guard);
                continue;
            }
            ToReceiver::Finish => return Ok(()),
        };
        let outcome = match spec.transport {
            Transport::Iceoryx2 => iox::receive_case(&node, &spec, &mut control),
            Transport::UnixSocketPostcard => uds::receive_case(&spec, &mut control),
        };
        match outcome {
            Ok(outcome) => control.send(&ToSender::Done(outcome))?,
            Err(e) => {
                control.send(&ToSender::Failed(format!("{e:#}")))?;
                return Err(e);
            }
        }
    }
}
