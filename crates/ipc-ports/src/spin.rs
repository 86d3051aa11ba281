//! Waiting for a message that is due soon by polling instead of sleeping.
//!
//! Waking a sleeping process on another CPU of a virtual machine is slow
//! (the idle CPU must be woken); reading shared memory that a process is
//! polling is orders of magnitude faster (figures, and the commands that
//! measure them, in `docs/measurements.md`). So a receiver that knows a
//! message is *due* polls for a bounded while, and sleeps on its wake-up
//! event otherwise: no spinning when idle, and a spin that finds nothing ends
//! in the usual sleep, so a late message costs the usual wake.
//!
//! Two kinds of "due":
//! - an answer to what the receiver just sent (the simulator waits for the
//!   command after publishing an interaction: it comes within the learner's
//!   and planner's computation), polled for at most a fixed budget;
//! - a periodic message whose arrival an [`ArrivalPredictor`] estimates from
//!   the recent intervals (the learner's next interaction comes one gait
//!   execution after its last table): the receiver sleeps until shortly
//!   before, then polls.

use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use ipc_types::monotonic_now_ns;

use crate::{Result, Service};

/// How long a receiver polls for a message that is due, and (for periodic
/// messages) how long before the predicted arrival it starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PollPolicy {
    /// Longest poll; then the receiver sleeps on its wake-up event.
    pub budget: Duration,
    /// For a periodic message: poll from this long before the shortest
    /// recent interval to this long after the longest.
    pub margin: Duration,
}

impl Default for PollPolicy {
    /// A gait execution's duration varies, and on a shared machine now and
    /// then runs well over its usual length, while the learner and planner
    /// answer much faster than that: polling starts 1 ms before the shortest
    /// recent interval and goes on for up to 20 ms, so that a slow execution
    /// is still caught polling. A poll usually ends long before the budget,
    /// when the message comes. The durations these margins were chosen from
    /// are in `docs/measurements.md`.
    fn default() -> Self {
        Self {
            budget: Duration::from_millis(20),
            margin: Duration::from_millis(1),
        }
    }
}

/// Polls `arrived` until it is true (returns true) or `budget` has passed
/// (returns false). After each check that finds nothing it yields the CPU
/// to any other runnable thread: two processes polling on one CPU, or one
/// polling beside one computing, must not wait for each other's time slice.
pub fn spin_until(budget: Duration, mut arrived: impl FnMut() -> Result<bool>) -> Result<bool> {
    let start = Instant::now();
    loop {
        if arrived()? {
            return Ok(true);
        }
        if start.elapsed() >= budget {
            return Ok(false);
        }
        std::thread::yield_now();
    }
}

/// The next periodic message a receiver waits for: it answers what the
/// receiver itself last sent (the learner's next interaction follows its
/// table by one gait execution, the planner's next table its command), so
/// the receiver can sleep until shortly before it and then poll.
///
/// Times are CLOCK_MONOTONIC nanoseconds, the clock the messages are
/// stamped with, so the send stamp serves both the prediction and the wait.
#[derive(Clone, Debug)]
pub struct DueMessage {
    policy: Option<PollPolicy>,
    predictor: ArrivalPredictor,
    /// When this process last sent what the message answers.
    sent_ns: Option<u64>,
    /// Whether a wait for the message is still to be done.
    due: bool,
}

impl DueMessage {
    /// Polls as `policy` says, or never (`None`: always woken by events).
    pub fn new(policy: Option<PollPolicy>) -> Self {
        Self {
            policy,
            predictor: ArrivalPredictor::new(policy.map_or(Duration::ZERO, |p| p.margin)),
            sent_ns: None,
            due: false,
        }
    }

    /// This process sent, at `sent_ns`, what the next message answers.
    pub fn sent(&mut self, sent_ns: u64) {
        self.sent_ns = Some(sent_ns);
        self.due = true;
    }

    /// The message came at `received_ns`: the interval since the send
    /// teaches the prediction.
    pub fn arrived(&mut self, received_ns: u64) {
        if let Some(sent) = self.sent_ns.take() {
            self.predictor
                .observe(Duration::from_nanos(received_ns.saturating_sub(sent)));
        }
    }

    /// Forgets the intervals (after a replay, whose intervals are not a
    /// gait's).
    pub fn reset(&mut self) {
        self.predictor.reset();
        self.sent_ns = None;
    }

    /// If the message is due and this receiver polls: sleeps on `listener`
    /// until shortly before it (a wake-up before looks for the message and
    /// sleeps on), then polls `arrived` for at most the policy's budget.
    /// Returns whether the message arrived; false at once otherwise (the
    /// caller then sleeps on its wake-up event as usual).
    pub fn wait(
        &mut self,
        listener: &Listener<Service>,
        mut arrived: impl FnMut() -> Result<bool>,
    ) -> Result<bool> {
        let due = std::mem::take(&mut self.due);
        let (Some(policy), Some(sent), Some(from), true) =
            (self.policy, self.sent_ns, self.predictor.poll_from(), due)
        else {
            return Ok(false);
        };
        let from_ns = sent.saturating_add(u64::try_from(from.as_nanos()).unwrap_or(u64::MAX));
        // Sleep until it is due. A wake-up before it is a stale one (of a
        // message found by polling) or one for another message, which can
        // wait: look, then sleep on. Bounded, in case the wake-ups never stop.
        for _ in 0..MAX_EARLY_WAKE_UPS {
            listener.try_wait(|_| {})?;
            if arrived()? {
                return Ok(true);
            }
            let wait = Duration::from_nanos(from_ns.saturating_sub(monotonic_now_ns()));
            if wait.is_zero() || !crate::sleep_precisely_until_woken(listener, wait)? {
                break;
            }
        }
        spin_until(policy.budget, arrived)
    }
}

/// Wake-ups before a message is due after which [`DueMessage::wait`] stops
/// sleeping and polls.
const MAX_EARLY_WAKE_UPS: usize = 8;

/// Intervals an [`ArrivalPredictor`] remembers.
const REMEMBERED: usize = 8;

/// Estimates when a periodic message is next due from the last few
/// intervals between a reference event (the receiver's own send) and the
/// message's arrival: polling starts `margin` before the shortest of them,
/// so the usual spread is caught, and an early outlier only costs the usual
/// wake-up.
#[derive(Clone, Debug)]
pub struct ArrivalPredictor {
    recent: [Duration; REMEMBERED],
    len: usize,
    next: usize,
    margin: Duration,
}

impl ArrivalPredictor {
    /// A predictor that starts polling `margin` before the expected arrival.
    pub fn new(margin: Duration) -> Self {
        Self {
            recent: [Duration::ZERO; REMEMBERED],
            len: 0,
            next: 0,
            margin,
        }
    }

    /// Records that the message came `interval` after its reference event.
    pub fn observe(&mut self, interval: Duration) {
        self.recent[self.next] = interval;
        self.next = (self.next + 1) % REMEMBERED;
        self.len = (self.len + 1).min(REMEMBERED);
    }

    /// Forgets the intervals (a new episode may differ).
    pub fn reset(&mut self) {
        self.len = 0;
        self.next = 0;
    }

    /// When to start polling, counted from the reference event: the
    /// shortest recent interval less the margin; `None` before the first
    /// interval (sleep on the event until then).
    pub fn poll_from(&self) -> Option<Duration> {
        let shortest = self.recent[..self.len].iter().min()?;
        Some(shortest.saturating_sub(self.margin))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polling_starts_a_margin_before_the_shortest_recent_interval() {
        let ms = Duration::from_millis;
        let mut p = ArrivalPredictor::new(ms(2));
        assert_eq!(p.poll_from(), None);
        p.observe(ms(25));
        assert_eq!(p.poll_from(), Some(ms(23)));
        for t in [24, 30] {
            p.observe(ms(t));
        }
        assert_eq!(p.poll_from(), Some(ms(22)));
        // The oldest intervals are forgotten.
        for _ in 0..REMEMBERED {
            p.observe(ms(40));
        }
        assert_eq!(p.poll_from(), Some(ms(38)));
        p.reset();
        assert_eq!(p.poll_from(), None);
        // A margin longer than the interval polls at once.
        let mut q = ArrivalPredictor::new(Duration::from_secs(1));
        q.observe(ms(5));
        assert_eq!(q.poll_from(), Some(Duration::ZERO));
    }

    #[test]
    fn a_spin_ends_when_the_message_arrives_or_the_budget_is_spent() {
        let mut calls = 0;
        assert!(
            spin_until(Duration::from_secs(10), || {
                calls += 1;
                Ok(calls == 3)
            })
            .unwrap()
        );
        assert_eq!(calls, 3);
        assert!(!spin_until(Duration::from_millis(1), || Ok(false)).unwrap());
    }
}
