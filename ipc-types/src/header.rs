//! The header every message carries, and the clock that stamps it.

use iceoryx2::prelude::ZeroCopySend;

/// Nanoseconds on CLOCK_MONOTONIC: the same clock in every process of the
/// machine, so `receive time - header.timestamp_ns` is a hop's latency.
pub fn monotonic_now_ns() -> u64 {
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `now` is a valid, writable timespec; CLOCK_MONOTONIC exists on
    // every Linux and macOS, and clock_gettime writes nothing else.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut now) };
    if rc != 0 {
        return 0;
    }
    (now.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(now.tv_nsec as u64)
}

/// Carried first in every message: when it was sent, its place in its
/// publisher's stream, and which robot, episode and control step it is about.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[repr(C)]
#[type_name("colearn.MessageHeader.v1")]
pub struct MessageHeader {
    /// When the message was complete and handed to the transport,
    /// nanoseconds on CLOCK_MONOTONIC ([`monotonic_now_ns`]).
    pub timestamp_ns: u64,
    /// Counts the publisher's messages on this service, from 0.
    pub sequence: u64,
    /// The episode the message belongs to.
    pub episode: u64,
    /// The robot it is about.
    pub robot_id: u32,
    /// The control step of the episode it belongs to (0 = before the first
    /// gait is executed).
    pub step: u32,
}

const _: () = assert!(size_of::<MessageHeader>() == 32);
const _: () = assert!(align_of::<MessageHeader>() == 8);

impl MessageHeader {
    /// A header stamped now.
    pub fn new(robot_id: u32, episode: u64, step: u32, sequence: u64) -> Self {
        Self {
            timestamp_ns: monotonic_now_ns(),
            sequence,
            episode,
            robot_id,
            step,
        }
    }

    /// Restamps the header with the current time: call it last, just before
    /// the message is sent.
    pub fn stamp_now(&mut self) {
        self.timestamp_ns = monotonic_now_ns();
    }

    /// Nanoseconds from the stamp to `now_ns` (0 if the stamp is later).
    pub fn age_ns(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.timestamp_ns)
    }
}
