//! The request-response messages: episode upload (robot -> archive) and
//! process swap (`colearn swap` -> the running supervisor).
//!
//! Like the publish-subscribe messages they are `#[repr(C)]` without implicit
//! padding, with their layout asserted at compile time, and enumerations
//! travel as `u32` decoded with checks.

use crate::header::MessageHeader;
use crate::messages::ProcessRole;
use iceoryx2::prelude::ZeroCopySend;

/// The request user header of an episode upload. The request payload is a
/// `[u8]` slice: the episode, postcard-encoded (`dynamics::Episode`), which
/// is variable-sized and read once, so a serialised form is the right fit
/// (large messages travel as serde + postcard; see `docs/architecture.md`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("colearn.EpisodeUploadHeader.v1")]
pub struct EpisodeUploadHeader {
    /// Robot, episode (the robot's episode index), step (0), time, sequence.
    pub header: MessageHeader,
    /// The episode's 128-bit id as (high, low) 64-bit halves: a `u128` field
    /// would force 16-byte alignment.
    pub episode_id: [u64; 2],
    /// Bytes of the payload, which the archive checks against the slice.
    pub payload_len: u32,
    /// Which attempt this is, from 1 (for the archive's log).
    pub attempt: u32,
}

const _: () = assert!(size_of::<EpisodeUploadHeader>() == 56);
const _: () = assert!(align_of::<EpisodeUploadHeader>() == 8);

/// Splits a 128-bit episode id into the wire's (high, low) halves.
pub const fn split_episode_id(id: u128) -> [u64; 2] {
    [(id >> 64) as u64, id as u64]
}

/// Joins the wire's (high, low) halves into a 128-bit episode id.
pub const fn join_episode_id(halves: [u64; 2]) -> u128 {
    ((halves[0] as u128) << 64) | halves[1] as u128
}

/// What the archive did with an uploaded episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum UploadOutcome {
    /// Durably stored by this request.
    Stored = 1,
    /// Already stored (a retried upload); nothing changed.
    AlreadyStored = 2,
    /// Refused for good: malformed, of another repertoire, or a different
    /// episode under an id already stored. Retrying cannot help.
    Rejected = 3,
    /// Not stored because of a fault on the archive's side (the disk, the
    /// database); the robot keeps the episode and retries later.
    RetryLater = 4,
}

impl UploadOutcome {
    /// Every outcome.
    pub const ALL: [Self; 4] = [
        Self::Stored,
        Self::AlreadyStored,
        Self::Rejected,
        Self::RetryLater,
    ];

    /// The outcome with this wire value, if any.
    pub fn from_wire(value: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|o| *o as u32 == value)
    }

    /// Whether the archive holds the episode now.
    pub fn is_stored(self) -> bool {
        matches!(self, Self::Stored | Self::AlreadyStored)
    }

    /// A short name for logs and CSV.
    pub fn name(self) -> &'static str {
        match self {
            Self::Stored => "stored",
            Self::AlreadyStored => "already-stored",
            Self::Rejected => "rejected",
            Self::RetryLater => "retry-later",
        }
    }
}

/// The archive's answer to an upload, sent only once the outcome is final
/// (for [`UploadOutcome::Stored`]: after the commit reached the disk).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("colearn.UploadReceipt.v1")]
pub struct UploadReceipt {
    /// The request's robot and episode; the archive's time and sequence.
    pub header: MessageHeader,
    /// The episode's id, as in the request.
    pub episode_id: [u64; 2],
    /// An [`UploadOutcome`] as `u32` (see [`UploadReceipt::outcome`]).
    pub outcome: u32,
    /// Zero.
    pub reserved: u32,
}

const _: () = assert!(size_of::<UploadReceipt>() == 56);
const _: () = assert!(align_of::<UploadReceipt>() == 8);

impl UploadReceipt {
    /// The outcome; `None` if the wire value is unknown.
    pub fn outcome(&self) -> Option<UploadOutcome> {
        UploadOutcome::from_wire(self.outcome)
    }
}

/// Asks the supervisor of a running pipeline to swap one of its processes
/// for a fresh one (`colearn swap ROLE`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("colearn.SwapRequest.v1")]
pub struct SwapRequest {
    /// Robot, time, sequence (episode and step unused: 0).
    pub header: MessageHeader,
    /// A [`ProcessRole`] as `u32` (see [`SwapRequest::role`]).
    pub role: u32,
    /// Zero.
    pub reserved: u32,
}

const _: () = assert!(size_of::<SwapRequest>() == 40);
const _: () = assert!(align_of::<SwapRequest>() == 8);

impl SwapRequest {
    /// The role to swap; `None` if the wire value is unknown.
    pub fn role(&self) -> Option<ProcessRole> {
        ProcessRole::from_wire(self.role)
    }
}

/// How a swap ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum SwapOutcome {
    /// The new process caught up and the old one was stopped.
    Done = 1,
    /// Another swap of that role is under way; try again after it.
    Busy = 2,
    /// That role cannot be swapped (the simulator holds the robot; the
    /// archive and supervisor are not swapped this way), or is unknown.
    NotSwappable = 3,
    /// The new process did not catch up in time or could not start; the old
    /// one keeps running.
    Failed = 4,
    /// The run ended before the swap could complete.
    RunEnded = 5,
}

impl SwapOutcome {
    /// Every outcome.
    pub const ALL: [Self; 5] = [
        Self::Done,
        Self::Busy,
        Self::NotSwappable,
        Self::Failed,
        Self::RunEnded,
    ];

    /// The outcome with this wire value, if any.
    pub fn from_wire(value: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|o| *o as u32 == value)
    }
}

/// The supervisor's answer to a [`SwapRequest`], sent when the swap is over.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("colearn.SwapReply.v1")]
pub struct SwapReply {
    /// The step the robot was at when the swap ended.
    pub header: MessageHeader,
    /// The role, as requested.
    pub role: u32,
    /// A [`SwapOutcome`] as `u32` (see [`SwapReply::outcome`]).
    pub outcome: u32,
    /// The process that was replaced (0 if none).
    pub old_pid: u32,
    /// The process that replaced it (0 if none).
    pub new_pid: u32,
}

const _: () = assert!(size_of::<SwapReply>() == 48);
const _: () = assert!(align_of::<SwapReply>() == 8);

impl SwapReply {
    /// The outcome; `None` if the wire value is unknown.
    pub fn outcome(&self) -> Option<SwapOutcome> {
        SwapOutcome::from_wire(self.outcome)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episode_ids_survive_the_wire_halves() {
        for id in [0u128, 1, u128::MAX, (7u128 << 96) | (3 << 64) | 42] {
            assert_eq!(join_episode_id(split_episode_id(id)), id);
        }
    }

    #[test]
    fn unknown_wire_values_decode_to_none() {
        for o in UploadOutcome::ALL {
            assert_eq!(UploadOutcome::from_wire(o as u32), Some(o));
        }
        assert_eq!(UploadOutcome::from_wire(0), None);
        assert_eq!(UploadOutcome::from_wire(99), None);
        for o in SwapOutcome::ALL {
            assert_eq!(SwapOutcome::from_wire(o as u32), Some(o));
        }
        assert_eq!(SwapOutcome::from_wire(0), None);
        let request = SwapRequest {
            role: 77,
            ..SwapRequest::default()
        };
        assert_eq!(request.role(), None);
    }
}
