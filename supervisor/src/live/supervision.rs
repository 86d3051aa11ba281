//! The supervisor's decisions as plain state fed plain events: robot states
//! seen, heartbeats, swap requests, processes that exited, the clock.
//! [`Supervision`] answers each with the [`Action`]s to take; the watch loop
//! in [`super::run`] only carries them out on the real processes, so every
//! rule here (when a fault is due, when a swap is complete, what a restart
//! costs, what a request for an unknown role gets) is tested without
//! processes or IPC.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use ipc_types::{Health, ProcessRole, SwapOutcome};

use super::actions::{Kill, Role, Swap};

/// The limits of a run's supervision.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    /// Restarts allowed per role before the run fails.
    pub max_restarts: usize,
    /// How long a swap's new process may take to catch up.
    pub swap_timeout: Duration,
}

/// What the watch loop must do.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// SIGKILL `role` (fault injection); it is restarted once `down_for` has
    /// passed.
    Kill {
        /// Which process.
        role: Role,
        /// How long it stays down.
        down_for: Duration,
    },
    /// Start `role`'s successor beside it, then report
    /// [`Supervision::swap_started`] or [`Supervision::swap_not_started`].
    StartSwap {
        /// Which process.
        role: Role,
    },
    /// The successor has caught up: it replaces the old process, which is
    /// stopped; a `colearn swap` that asked is answered Done.
    CompleteSwap {
        /// Which process.
        role: Role,
    },
    /// The swap is given up: the successor is stopped (if it runs), the old
    /// process keeps running; a `colearn swap` that asked is answered Failed.
    AbandonSwap {
        /// Which process.
        role: Role,
        /// Why.
        why: String,
    },
    /// Answer the swap request just received at once (the wire role it
    /// named, as received).
    Answer {
        /// The role the request named.
        role: u32,
        /// The answer.
        outcome: SwapOutcome,
    },
    /// Start `role` again (it died).
    Restart {
        /// Which process.
        role: Role,
    },
    /// The run cannot go on: `role` died too often.
    Fail {
        /// Which process.
        role: Role,
        /// Why.
        why: String,
    },
    /// The simulator finished the run: stop the others.
    Finish,
}

/// What happened to the processes during a run.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RunEvents {
    /// Restarts of dead processes, as (role, robot states seen by then).
    pub restarts: Vec<(&'static str, usize)>,
    /// Completed swaps, as (role, robot states seen when the old one stopped).
    pub swaps: Vec<(&'static str, usize)>,
    /// Swaps given up, as (role, why).
    pub failed_swaps: Vec<(&'static str, String)>,
    /// Per episode (as the robot numbers them), the adaptation-system
    /// version of its first prediction table (mixture learners only; a
    /// learner takes a new version only where an episode starts).
    pub system_versions: std::collections::BTreeMap<u64, u64>,
}

/// A swap under way.
#[derive(Clone, Copy, Debug)]
struct SwapUnderWay {
    role: Role,
    /// The successor's pid, once started.
    new_pid: Option<u32>,
    started: Instant,
    /// Whether a `colearn swap` asked for it (and waits for the answer).
    asked: bool,
}

/// One run's supervision between events.
#[derive(Clone, Debug)]
pub struct Supervision {
    limits: Limits,
    kills: Vec<Kill>,
    swaps: Vec<Swap>,
    states_seen: usize,
    /// The robot's latest (episode, step).
    at: (u64, u32),
    swapping: Option<SwapUnderWay>,
    held_down: HashMap<Role, Instant>,
    events: RunEvents,
}

impl Supervision {
    /// A run with these faults and swaps to inject.
    pub fn new(limits: Limits, kills: Vec<Kill>, swaps: Vec<Swap>) -> Self {
        Self {
            limits,
            kills,
            swaps,
            states_seen: 0,
            at: (0, 0),
            swapping: None,
            held_down: HashMap::new(),
            events: RunEvents::default(),
        }
    }

    /// What happened so far.
    pub fn events(&self) -> &RunEvents {
        &self.events
    }

    /// The robot's latest (episode, step).
    pub fn at(&self) -> (u64, u32) {
        self.at
    }

    /// Robot states seen.
    pub fn states_seen(&self) -> usize {
        self.states_seen
    }

    /// The robot published its state for (episode, step).
    pub fn on_state(&mut self, episode: u64, step: u32) {
        self.states_seen += 1;
        self.at = (episode, step);
    }

    /// A prediction table of `episode` came from adaptation system
    /// `version`.
    pub fn on_system_version(&mut self, episode: u64, version: u64) {
        self.events
            .system_versions
            .entry(episode)
            .or_insert(version);
    }

    /// Kills and scheduled swaps now due (one swap at a time).
    pub fn due(&mut self, now: Instant) -> Vec<Action> {
        let states = self.states_seen;
        let mut actions = Vec::new();
        for k in self.kills.extract_if(.., |k| states >= k.after_states) {
            self.held_down.insert(k.role, now + k.down_for);
            actions.push(Action::Kill {
                role: k.role,
                down_for: k.down_for,
            });
        }
        if self.swapping.is_none()
            && let Some(i) = self.swaps.iter().position(|s| states >= s.after_states)
        {
            let role = self.swaps.remove(i).role;
            actions.push(self.begin_swap(role, false, now));
        }
        actions
    }

    fn begin_swap(&mut self, role: Role, asked: bool, now: Instant) -> Action {
        self.swapping = Some(SwapUnderWay {
            role,
            new_pid: None,
            started: now,
            asked,
        });
        Action::StartSwap { role }
    }

    /// A `colearn swap` asks to swap the wire role `role`.
    pub fn on_swap_request(&mut self, role: u32, now: Instant) -> Action {
        let known = ProcessRole::from_wire(role).and_then(Role::from_process_role);
        match known {
            _ if self.swapping.is_some() => Action::Answer {
                role,
                outcome: SwapOutcome::Busy,
            },
            Some(r) if r.swappable() => self.begin_swap(r, true, now),
            // An unknown role, or one that cannot be swapped, is answered
            // for what it named, never as another role.
            _ => Action::Answer {
                role,
                outcome: SwapOutcome::NotSwappable,
            },
        }
    }

    /// Whether the swap under way was asked for by a `colearn swap`.
    pub fn swap_asked(&self) -> bool {
        self.swapping.is_some_and(|s| s.asked)
    }

    /// The successor of the swap under way started as `pid`.
    pub fn swap_started(&mut self, pid: u32) {
        if let Some(s) = &mut self.swapping {
            s.new_pid = Some(pid);
        }
    }

    /// The successor could not be started: the swap is over.
    pub fn swap_not_started(&mut self, why: String) -> Option<Action> {
        let swap = self.swapping.take()?;
        self.events
            .failed_swaps
            .push((swap.role.name(), why.clone()));
        Some(Action::AbandonSwap {
            role: swap.role,
            why,
        })
    }

    /// A heartbeat: the swap is complete when the successor's reaches the
    /// robot's current step.
    pub fn on_heartbeat(&mut self, health: &Health) -> Option<Action> {
        let swap = self.swapping?;
        let caught_up = Some(health.pid) == swap.new_pid
            && health.role() == Some(swap.role.process_role())
            && (health.header.episode, health.header.step) >= self.at;
        if !caught_up {
            return None;
        }
        self.swapping = None;
        self.events.swaps.push((swap.role.name(), self.states_seen));
        Some(Action::CompleteSwap { role: swap.role })
    }

    /// Checks the swap under way: `successor_exited` says whether (and how)
    /// the successor died.
    pub fn check_swap(&mut self, successor_exited: Option<String>, now: Instant) -> Option<Action> {
        let swap = self.swapping?;
        let why = match successor_exited {
            Some(status) => format!("the new process exited ({status})"),
            None if now.duration_since(swap.started) > self.limits.swap_timeout => format!(
                "the new process did not catch up in {:?}",
                self.limits.swap_timeout
            ),
            None => return None,
        };
        self.swap_not_started(why)
    }

    /// `role` exited (`success`: with status 0; `status`: how, for logs).
    pub fn on_exit(
        &mut self,
        role: Role,
        success: bool,
        status: &str,
        now: Instant,
    ) -> Option<Action> {
        if role == Role::Simulator && success {
            return Some(Action::Finish);
        }
        if self.held_down.get(&role).is_some_and(|until| now < *until) {
            return None; // killed on purpose, down for a while yet
        }
        let restarts = self
            .events
            .restarts
            .iter()
            .filter(|r| r.0 == role.name())
            .count();
        if restarts >= self.limits.max_restarts {
            return Some(Action::Fail {
                role,
                why: format!(
                    "the {} died ({status}) {} times",
                    role.name(),
                    self.limits.max_restarts
                ),
            });
        }
        self.events.restarts.push((role.name(), self.states_seen));
        Some(Action::Restart { role })
    }

    /// The run ends: the swap still under way, if any.
    pub fn end(&mut self) -> Option<Role> {
        self.swapping.take().map(|s| s.role)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::MessageHeader;

    const LIMITS: Limits = Limits {
        max_restarts: 2,
        swap_timeout: Duration::from_secs(10),
    };

    fn health(role: ProcessRole, pid: u32, episode: u64, step: u32) -> Health {
        Health::new(
            MessageHeader::new(1, episode, step, 0),
            pid,
            role,
            ipc_types::ProcessState::Running,
            step,
        )
    }

    #[test]
    fn a_kill_is_due_after_its_states_and_the_process_stays_down_for_its_time() {
        let t0 = Instant::now();
        let kill = "archive@2+5".parse().unwrap();
        let mut s = Supervision::new(LIMITS, vec![kill], vec![]);
        s.on_state(0, 0);
        assert!(s.due(t0).is_empty());
        s.on_state(0, 1);
        assert_eq!(
            s.due(t0),
            [Action::Kill {
                role: Role::Archive,
                down_for: Duration::from_secs(5)
            }]
        );
        assert!(s.due(t0).is_empty(), "once");
        // Dead, but held down: not restarted before its time.
        assert_eq!(s.on_exit(Role::Archive, false, "killed", t0), None);
        let later = t0 + Duration::from_secs(6);
        assert_eq!(
            s.on_exit(Role::Archive, false, "killed", later),
            Some(Action::Restart {
                role: Role::Archive
            })
        );
    }

    #[test]
    fn a_swap_completes_only_when_the_successor_s_heartbeat_reaches_the_robot() {
        let t0 = Instant::now();
        let swap = "learner@1".parse().unwrap();
        let mut s = Supervision::new(LIMITS, vec![], vec![swap]);
        s.on_state(0, 0);
        assert_eq!(
            s.due(t0),
            [Action::StartSwap {
                role: Role::Learner
            }]
        );
        s.swap_started(42);
        s.on_state(0, 3);
        // The old learner's heartbeat, and the successor's while it replays.
        assert_eq!(s.on_heartbeat(&health(ProcessRole::Learner, 7, 0, 3)), None);
        assert_eq!(
            s.on_heartbeat(&health(ProcessRole::Learner, 42, 0, 2)),
            None
        );
        // Another role with the successor's pid is not it.
        assert_eq!(
            s.on_heartbeat(&health(ProcessRole::Planner, 42, 0, 3)),
            None
        );
        assert_eq!(
            s.on_heartbeat(&health(ProcessRole::Learner, 42, 0, 3)),
            Some(Action::CompleteSwap {
                role: Role::Learner
            })
        );
        assert_eq!(s.events().swaps, [("learner", 2)]);
    }

    #[test]
    fn a_swap_that_does_not_catch_up_or_dies_is_abandoned() {
        let t0 = Instant::now();
        let mut s = Supervision::new(LIMITS, vec![], vec![]);
        let role = ProcessRole::Planner as u32;
        assert_eq!(
            s.on_swap_request(role, t0),
            Action::StartSwap {
                role: Role::Planner
            }
        );
        assert!(s.swap_asked());
        s.swap_started(9);
        assert_eq!(s.check_swap(None, t0 + Duration::from_secs(1)), None);
        assert!(matches!(
            s.check_swap(None, t0 + Duration::from_secs(11)),
            Some(Action::AbandonSwap {
                role: Role::Planner,
                ..
            })
        ));
        s.on_swap_request(role, t0);
        assert!(matches!(
            s.check_swap(Some("exit status 1".into()), t0),
            Some(Action::AbandonSwap { .. })
        ));
        assert_eq!(s.events().failed_swaps.len(), 2);
    }

    #[test]
    fn swap_requests_are_answered_for_the_role_they_name() {
        let t0 = Instant::now();
        let mut s = Supervision::new(LIMITS, vec![], vec![]);
        for role in [
            ProcessRole::Archive as u32,
            ProcessRole::Simulator as u32,
            77,
        ] {
            assert_eq!(
                s.on_swap_request(role, t0),
                Action::Answer {
                    role,
                    outcome: SwapOutcome::NotSwappable
                }
            );
        }
        s.on_swap_request(ProcessRole::Learner as u32, t0);
        assert_eq!(
            s.on_swap_request(ProcessRole::Planner as u32, t0),
            Action::Answer {
                role: ProcessRole::Planner as u32,
                outcome: SwapOutcome::Busy
            }
        );
    }

    #[test]
    fn a_dead_process_is_restarted_until_the_limit_and_the_simulator_s_success_ends_the_run() {
        let t0 = Instant::now();
        let mut s = Supervision::new(LIMITS, vec![], vec![]);
        for _ in 0..LIMITS.max_restarts {
            assert_eq!(
                s.on_exit(Role::Simulator, false, "signal 9", t0),
                Some(Action::Restart {
                    role: Role::Simulator
                })
            );
        }
        assert!(matches!(
            s.on_exit(Role::Simulator, false, "signal 9", t0),
            Some(Action::Fail { .. })
        ));
        assert_eq!(
            s.on_exit(Role::Simulator, true, "exit status 0", t0),
            Some(Action::Finish)
        );
    }
}
