//! Paced sending: one message per period, never bursting to catch up after a
//! stall. The sender sleeps for most of each period and spins only for the
//! last few microseconds: a sender spinning throughout would take a whole
//! core, and on a small machine the receiver (or its wake-up) would then wait
//! for the scheduler, which is not the transport's latency.

use ipc_types::monotonic_now_ns;
use std::time::Duration;

/// How early the sender wakes from a sleep to spin to the deadline: covers
/// the timer slack set by [`TimerSlack`] and the wake-up itself.
const SLEEP_MARGIN_NS: u64 = 20_000;

/// Releases the sender once per period.
#[derive(Debug)]
pub struct Pacer {
    period_ns: u64,
    next_ns: u64,
}

impl Pacer {
    /// The first [`Pacer::wait`] returns at once.
    pub fn new(period: Duration) -> Self {
        Self {
            period_ns: u64::try_from(period.as_nanos()).unwrap_or(u64::MAX),
            next_ns: monotonic_now_ns(),
        }
    }

    /// Sleeps, then spins, until the next period starts.
    pub fn wait(&mut self) {
        let mut now = monotonic_now_ns();
        while now < self.next_ns {
            let remaining = self.next_ns - now;
            if remaining > 2 * SLEEP_MARGIN_NS {
                std::thread::sleep(Duration::from_nanos(remaining - SLEEP_MARGIN_NS));
            } else {
                std::hint::spin_loop();
            }
            now = monotonic_now_ns();
        }
        // After a stall (the sender preempted), start afresh rather than
        // send a burst that would queue up.
        self.next_ns = self.next_ns.saturating_add(self.period_ns).max(now);
    }
}

/// Sets the calling thread's timer slack to 1 µs while alive (Linux's
/// default of 50 µs would make every paced sleep overshoot), and restores it.
#[derive(Debug)]
pub struct TimerSlack {
    previous: Option<libc::c_ulong>,
}

impl TimerSlack {
    /// Best effort: on failure (or off Linux) nothing changes.
    pub fn fine() -> Self {
        Self {
            previous: set_timer_slack_ns(1_000),
        }
    }
}

impl Drop for TimerSlack {
    fn drop(&mut self) {
        if let Some(previous) = self.previous {
            let _ = set_timer_slack_ns(previous);
        }
    }
}

#[cfg(target_os = "linux")]
fn set_timer_slack_ns(ns: libc::c_ulong) -> Option<libc::c_ulong> {
    // SAFETY: PR_GET/SET_TIMERSLACK take and return plain integers and
    // affect only the calling thread.
    unsafe {
        let previous = libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0);
        if previous < 0 {
            return None;
        }
        if libc::prctl(libc::PR_SET_TIMERSLACK, ns, 0, 0, 0) != 0 {
            return None;
        }
        Some(previous as libc::c_ulong)
    }
}

#[cfg(not(target_os = "linux"))]
fn set_timer_slack_ns(_ns: libc::c_ulong) -> Option<libc::c_ulong> {
    None
}
