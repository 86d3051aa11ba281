//! The benchmark's results: one [`CaseResult`] per (message, transport,
//! wake-up), and the table and summary lines printed from them.

use crate::cases::{MessageKind, Transport, Wake};
use std::fmt;
use std::time::Duration;

/// Where the receiver ran.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReceiverKind {
    /// A second process: the current executable re-run in receiver mode.
    Process,
    /// A thread of the calling process (for libtest harnesses, which cannot
    /// be re-run as a receiver).
    Thread,
}

/// Latencies of one case, microseconds (warm-up excluded).
#[derive(Clone, Debug, PartialEq)]
pub struct CaseResult {
    /// What was sent.
    pub kind: MessageKind,
    /// Over what.
    pub transport: Transport,
    /// How the receiver waited.
    pub wake: Wake,
    /// Bytes the transport moved per message: over iceoryx2, the sample
    /// (iceoryx2's header, the user header, the payload) written once into
    /// shared memory; over the baseline, the length-prefixed postcard frame
    /// written to the socket. Mean over the case (postcard's integers vary
    /// in length).
    pub bytes: u64,
    /// Messages sent, warm-up included.
    pub sent: u64,
    /// Messages received, warm-up included.
    pub received: u64,
    /// Latencies recorded (received after the warm-up).
    pub recorded: u64,
    /// Messages that failed the receipt checks (should be 0).
    pub invalid: u64,
    /// Median, µs (NaN if nothing was recorded).
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Maximum, µs.
    pub max_us: f64,
}

impl CaseResult {
    /// Whether every figure is a finite number from at least one message.
    pub fn is_complete(&self) -> bool {
        self.recorded > 0
            && [self.p50_us, self.p99_us, self.max_us]
                .iter()
                .all(|v| v.is_finite() && *v >= 0.0)
    }
}

/// Everything one [`crate::run`] measured.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchReport {
    /// One per (kind, transport, wake), in the order run.
    pub cases: Vec<CaseResult>,
    /// The message kinds, in the order run.
    pub kinds: Vec<MessageKind>,
    /// Where the receiver ran.
    pub receiver: ReceiverKind,
    /// What the scheduler granted the sender and the receiver.
    pub scheduling: String,
    /// CPUs available to this process.
    pub cpus: usize,
    /// Wall time of the whole run.
    pub elapsed: Duration,
}

impl BenchReport {
    /// The result of one case, if it ran.
    pub fn case(&self, kind: MessageKind, transport: Transport, wake: Wake) -> Option<&CaseResult> {
        self.cases
            .iter()
            .find(|c| c.kind == kind && c.transport == transport && c.wake == wake)
    }

    /// Whether every kind has every (transport, wake) case, each complete.
    pub fn is_complete(&self) -> bool {
        !self.kinds.is_empty()
            && self.kinds.iter().all(|&kind| {
                [Transport::Iceoryx2, Transport::UnixSocketPostcard]
                    .into_iter()
                    .all(|transport| {
                        [Wake::Polling, Wake::Event].into_iter().all(|wake| {
                            self.case(kind, transport, wake)
                                .is_some_and(CaseResult::is_complete)
                        })
                    })
            })
    }

    /// p99 over iceoryx2 divided by p99 over the baseline, for one kind and
    /// wake-up (NaN if either is missing).
    pub fn p99_ratio(&self, kind: MessageKind, wake: Wake) -> f64 {
        self.ratio(kind, wake, |c| c.p99_us)
    }

    /// The same for the medians.
    pub fn p50_ratio(&self, kind: MessageKind, wake: Wake) -> f64 {
        self.ratio(kind, wake, |c| c.p50_us)
    }

    fn ratio(&self, kind: MessageKind, wake: Wake, figure: fn(&CaseResult) -> f64) -> f64 {
        let iox = self.case(kind, Transport::Iceoryx2, wake);
        let baseline = self.case(kind, Transport::UnixSocketPostcard, wake);
        match (iox, baseline) {
            (Some(i), Some(b)) => figure(i) / figure(b),
            _ => f64::NAN,
        }
    }

    /// The closing lines, one per kind: `TYPE: iceoryx2 p99 N us, baseline
    /// p99 M us` (polling figures).
    pub fn summary_lines(&self) -> Vec<String> {
        self.kinds
            .iter()
            .map(|&kind| {
                let p99 = |transport| {
                    self.case(kind, transport, Wake::Polling)
                        .map_or(f64::NAN, |c| c.p99_us)
                };
                format!(
                    "{kind}: iceoryx2 p99 {:.2} us, baseline p99 {:.2} us",
                    p99(Transport::Iceoryx2),
                    p99(Transport::UnixSocketPostcard)
                )
            })
            .collect()
    }
}

/// One transport's columns: bytes moved per message, then p50 / p99 / max.
fn figures(case: Option<&CaseResult>) -> String {
    match case {
        Some(c) => format!(
            "{:>7} {:>8.2} {:>8.2} {:>9.2}",
            c.bytes, c.p50_us, c.p99_us, c.max_us
        ),
        None => format!("{:>7} {:>8} {:>8} {:>9}", "-", "-", "-", "-"),
    }
}

impl fmt::Display for BenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let receiver = match self.receiver {
            ReceiverKind::Process => "a separate process",
            ReceiverKind::Thread => "a thread of the sender's process",
        };
        writeln!(
            f,
            "IPC one-hop latency, us: receive time - send stamp (CLOCK_MONOTONIC); receiver in {receiver}; {} CPUs; {:.1} s",
            self.cpus,
            self.elapsed.as_secs_f64()
        )?;
        writeln!(f, "scheduling: {}", self.scheduling)?;
        writeln!(
            f,
            "{:<24} {:<8} | {:^35} | {:^35} | {:>6} {:>6} | recorded iox/base (invalid)",
            "message",
            "wake",
            "iceoryx2 bytes, p50 / p99 / max",
            "baseline bytes, p50 / p99 / max",
            "p50 x",
            "p99 x",
        )?;
        for &kind in &self.kinds {
            for wake in [Wake::Polling, Wake::Event] {
                let iox = self.case(kind, crate::Transport::Iceoryx2, wake);
                let base = self.case(kind, crate::Transport::UnixSocketPostcard, wake);
                let counts = |c: Option<&CaseResult>| {
                    c.map_or("-".to_owned(), |c| format!("{}/{}", c.recorded, c.sent))
                };
                let invalid = iox.map_or(0, |c| c.invalid) + base.map_or(0, |c| c.invalid);
                writeln!(
                    f,
                    "{:<24} {:<8} | {} | {} | {:>6.3} {:>6.3} | {} {} ({invalid})",
                    kind.to_string(),
                    wake.to_string(),
                    figures(iox),
                    figures(base),
                    self.p50_ratio(kind, wake),
                    self.p99_ratio(kind, wake),
                    counts(iox),
                    counts(base),
                )?;
            }
        }
        writeln!(
            f,
            "(bytes = moved per message: iceoryx2, the shared-memory sample (header, user header, payload) written once; baseline, the length-prefixed postcard frame written to the socket)"
        )?;
        writeln!(
            f,
            "(p50 x, p99 x = iceoryx2 / baseline; recorded = latencies kept / messages sent, warm-up included in sent)"
        )?;
        for line in self.summary_lines() {
            writeln!(f, "{line}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case(kind: MessageKind, transport: Transport, wake: Wake, p99_us: f64) -> CaseResult {
        CaseResult {
            kind,
            transport,
            wake,
            bytes: match transport {
                Transport::Iceoryx2 => 64,
                Transport::UnixSocketPostcard => 40,
            },
            sent: 10,
            received: 10,
            recorded: 8,
            invalid: 0,
            p50_us: p99_us / 2.0,
            p99_us,
            max_us: p99_us * 2.0,
        }
    }

    #[test]
    fn report_ends_with_one_polling_line_per_kind_and_knows_when_complete() {
        let kinds = vec![
            MessageKind::Command,
            MessageKind::PredictionTable { gaits: 753 },
        ];
        let mut cases = Vec::new();
        for &kind in &kinds {
            for wake in [Wake::Polling, Wake::Event] {
                cases.push(case(kind, Transport::Iceoryx2, wake, 1.5));
                cases.push(case(kind, Transport::UnixSocketPostcard, wake, 6.0));
            }
        }
        let mut report = BenchReport {
            cases,
            kinds,
            receiver: ReceiverKind::Process,
            scheduling: "default scheduling".to_owned(),
            cpus: 2,
            elapsed: Duration::from_secs(1),
        };
        assert!(report.is_complete());
        assert_eq!(report.p99_ratio(MessageKind::Command, Wake::Polling), 0.25);
        let text = report.to_string();
        // Each transport's columns start with the bytes it moved.
        let row = text
            .lines()
            .find(|l| l.starts_with("Command") && l.contains("polling"))
            .unwrap();
        let columns: Vec<&str> = row.split('|').map(str::trim).collect();
        assert!(columns[1].starts_with("64 "), "{row}");
        assert!(columns[2].starts_with("40 "), "{row}");
        let last: Vec<&str> = text.lines().rev().take(2).collect();
        assert_eq!(
            last,
            [
                "PredictionTable[753]: iceoryx2 p99 1.50 us, baseline p99 6.00 us",
                "Command: iceoryx2 p99 1.50 us, baseline p99 6.00 us",
            ]
        );
        report.cases[3].p99_us = f64::NAN;
        assert!(!report.is_complete());
        report.cases.pop();
        assert!(!report.is_complete());
    }
}
