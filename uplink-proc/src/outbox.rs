//! What the uplink still owes the archive, as plain state: the episodes
//! spooled and not yet answered for good, and when each may be sent again.
//!
//! One rule: an episode leaves the outbox (and the spool) only on a final
//! answer, "stored" or "already had" ([`Action::Forget`]) or a refusal
//! ([`Action::SetAside`], kept on disk for a person). No reply, a reply
//! that does not decode, an unreachable archive or "retry later" wait
//! [`Outbox::delay`] (doubling from [`RETRY_FIRST`] to [`RETRY_MAX`]) and
//! go again; the archive's liveliness token coming back makes everything
//! due at once ([`Outbox::archive_back`]).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use dynamics::EpisodeId;
use ipc_types::UploadOutcome;

/// The first wait after a failed attempt.
pub const RETRY_FIRST: Duration = Duration::from_millis(100);
/// The longest wait between attempts (the archive's return is signalled
/// sooner by its liveliness token).
pub const RETRY_MAX: Duration = Duration::from_secs(5);

/// How one attempt ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Answer {
    /// The archive replied.
    Replied(UploadOutcome, String),
    /// No reply came (the archive was gone, or dropped it, or the query
    /// timed out), or it did not decode: the attempt says nothing.
    Silent(String),
}

/// What to do with the episode after an answer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Action {
    /// The archive holds it: remove it from the spool.
    Forget,
    /// The archive refused it for good: set its file aside.
    SetAside(String),
    /// Send it again, not before then.
    RetryAt(Instant),
}

#[derive(Clone, Debug)]
struct Entry {
    bytes: Vec<u8>,
    /// Attempts since the last success or the archive's return.
    failures: u32,
    /// Every attempt.
    attempts: u32,
    not_before: Instant,
}

/// The episodes waiting for the archive, in id order.
#[derive(Debug, Default)]
pub struct Outbox {
    entries: BTreeMap<EpisodeId, Entry>,
}

impl Outbox {
    /// The wait after `failures` failed attempts in a row.
    pub fn delay(failures: u32) -> Duration {
        let doubled = RETRY_FIRST.saturating_mul(1u32 << failures.saturating_sub(1).min(16));
        doubled.min(RETRY_MAX)
    }

    /// Takes episode `id` (encoded as `bytes`), due now. An id already
    /// waiting keeps its place and backoff (the spool holds one file per
    /// id, so the bytes are the same episode's).
    pub fn push(&mut self, id: EpisodeId, bytes: Vec<u8>, now: Instant) {
        self.entries.entry(id).or_insert(Entry {
            bytes,
            failures: 0,
            attempts: 0,
            not_before: now,
        });
    }

    /// Episodes waiting.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether none is waiting.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The first episode due at `now` (lowest id first), and its bytes.
    pub fn next_due(&self, now: Instant) -> Option<(EpisodeId, &[u8])> {
        self.entries
            .iter()
            .find(|(_, e)| e.not_before <= now)
            .map(|(id, e)| (*id, e.bytes.as_slice()))
    }

    /// When the next episode falls due, if any waits.
    pub fn next_wake(&self) -> Option<Instant> {
        self.entries.values().map(|e| e.not_before).min()
    }

    /// Attempts made for `id` so far, if it waits.
    pub fn attempts(&self, id: EpisodeId) -> Option<u32> {
        self.entries.get(&id).map(|e| e.attempts)
    }

    /// Records an attempt's `answer` for `id` and says what follows.
    pub fn answer(&mut self, id: EpisodeId, answer: Answer, now: Instant) -> Action {
        let retry = |entry: &mut Entry| {
            entry.failures += 1;
            entry.not_before = now + Self::delay(entry.failures);
            Action::RetryAt(entry.not_before)
        };
        let Some(entry) = self.entries.get_mut(&id) else {
            // Answered twice (a late reply): already settled.
            return Action::Forget;
        };
        entry.attempts += 1;
        match answer {
            Answer::Replied(UploadOutcome::Stored | UploadOutcome::AlreadyStored, _) => {
                self.entries.remove(&id);
                Action::Forget
            }
            Answer::Replied(UploadOutcome::Rejected, reason) => {
                self.entries.remove(&id);
                Action::SetAside(reason)
            }
            Answer::Replied(UploadOutcome::RetryLater, _) | Answer::Silent(_) => retry(entry),
        }
    }

    /// The archive is back: everything waiting is due now, its backoff
    /// reset.
    pub fn archive_back(&mut self, now: Instant) {
        for entry in self.entries.values_mut() {
            entry.failures = 0;
            entry.not_before = now;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_episode_leaves_only_on_a_final_answer_and_waits_longer_after_each_failure() {
        let t0 = Instant::now();
        let mut outbox = Outbox::default();
        let (a, b, c) = (EpisodeId(3), EpisodeId(1), EpisodeId(2));
        for id in [a, b, c] {
            outbox.push(id, vec![id.0 as u8], t0);
        }
        outbox.push(a, vec![99], t0); // same id: kept once
        assert_eq!(outbox.len(), 3);
        // Lowest id first.
        assert_eq!(outbox.next_due(t0), Some((b, &[1u8][..])));

        // b: silence, silence, retry later: waits 100, 200, 400 ms.
        let mut now = t0;
        for (k, answer) in [
            Answer::Silent("timeout".into()),
            Answer::Silent("no archive".into()),
            Answer::Replied(UploadOutcome::RetryLater, "disk".into()),
        ]
        .into_iter()
        .enumerate()
        {
            let Action::RetryAt(at) = outbox.answer(b, answer, now) else {
                panic!("not a retry");
            };
            assert_eq!(at - now, RETRY_FIRST * (1 << k));
            now = at;
        }
        assert_eq!(outbox.attempts(b), Some(3));
        // Meanwhile c is due, b is not.
        assert_eq!(outbox.next_due(t0).map(|d| d.0), Some(c));
        assert_eq!(
            outbox.answer(
                c,
                Answer::Replied(UploadOutcome::AlreadyStored, String::new()),
                t0
            ),
            Action::Forget
        );
        assert_eq!(
            outbox.answer(
                a,
                Answer::Replied(UploadOutcome::Rejected, "conflict".into()),
                t0
            ),
            Action::SetAside("conflict".into())
        );
        assert_eq!(outbox.len(), 1);
        // The archive comes back: b is due at once.
        outbox.archive_back(t0);
        assert_eq!(outbox.next_due(t0).map(|d| d.0), Some(b));
        assert_eq!(
            outbox.answer(b, Answer::Replied(UploadOutcome::Stored, String::new()), t0),
            Action::Forget
        );
        assert!(outbox.is_empty() && outbox.next_wake().is_none());
        // A late second answer settles nothing more.
        assert_eq!(
            outbox.answer(b, Answer::Silent(String::new()), t0),
            Action::Forget
        );
    }

    #[test]
    fn the_backoff_is_capped() {
        assert_eq!(Outbox::delay(1), RETRY_FIRST);
        assert_eq!(Outbox::delay(40), RETRY_MAX);
        assert!(Outbox::delay(6) <= RETRY_MAX);
    }
}
