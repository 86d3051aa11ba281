//! Which adaptation system a mixture learner uses, and when it takes a
//! newer one (issue 14): systems arrive at any time (the archive publishes
//! one after each clustering), but a learner changes its mixture only where
//! an episode starts, so no episode mixes two systems' predictions.

/// The system in use and the newest one waiting for the next episode.
#[derive(Clone, Debug)]
pub struct SystemSwitch<S> {
    current: u64,
    pending: Option<(u64, S)>,
}

impl<S> Default for SystemSwitch<S> {
    fn default() -> Self {
        Self::new(0)
    }
}

impl<S> SystemSwitch<S> {
    /// A switch whose learner uses version `current` (0: none).
    pub fn new(current: u64) -> Self {
        Self {
            current,
            pending: None,
        }
    }

    /// The version in use.
    pub fn current(&self) -> u64 {
        self.current
    }

    /// The version waiting for the next episode, if any.
    pub fn pending(&self) -> Option<u64> {
        self.pending.as_ref().map(|(v, _)| *v)
    }

    /// Offers `system` of `version`: kept if newer than the one in use and
    /// than any waiting (an older or repeated version, as a late joiner's
    /// history can bring, is ignored). Returns whether it was kept.
    pub fn offer(&mut self, version: u64, system: S) -> bool {
        if version <= self.current || self.pending().is_some_and(|p| version <= p) {
            return false;
        }
        self.pending = Some((version, system));
        true
    }

    /// At an episode boundary: the waiting system, which is now the one in
    /// use. Call [`Self::rejected`] if it cannot be used.
    pub fn take(&mut self) -> Option<(u64, S)> {
        let taken = self.pending.take()?;
        self.current = taken.0;
        Some(taken)
    }

    /// The system just taken could not be used: the learner keeps version
    /// `previous`.
    pub fn rejected(&mut self, previous: u64) {
        self.current = previous;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_newer_system_waits_and_the_newest_wins() {
        let mut s = SystemSwitch::new(2);
        assert!(!s.offer(2, "again"));
        assert!(!s.offer(1, "older"));
        assert!(s.offer(3, "v3"));
        assert!(s.offer(5, "v5"));
        assert!(!s.offer(4, "v4, after v5"));
        assert_eq!((s.current(), s.pending()), (2, Some(5)));
        assert_eq!(s.take(), Some((5, "v5")));
        assert_eq!((s.current(), s.pending()), (5, None));
        assert_eq!(s.take(), None);
    }

    #[test]
    fn a_rejected_system_leaves_the_previous_in_use() {
        let mut s = SystemSwitch::new(1);
        s.offer(2, ());
        s.take();
        s.rejected(1);
        assert_eq!(s.current(), 1);
        // The refused version may be offered again (a late joiner's
        // history brings it back) and is tried again at the next episode.
        assert!(s.offer(2, ()));
    }
}
