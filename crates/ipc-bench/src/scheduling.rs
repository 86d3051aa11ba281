//! Optional protection of the measured threads from the rest of the machine:
//! the sender and the receiver pinned to different CPUs, and their nice
//! value raised to -20. Both are best effort (pinning needs two CPUs, the
//! priority needs CAP_SYS_NICE) and undone when the run ends; what took
//! effect is reported, so figures are never presented as protected when they
//! were not.

use serde::{Deserialize, Serialize};

/// What to ask of the scheduler for one side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SchedulingRequest {
    /// Pin the thread to this CPU.
    pub cpu: Option<usize>,
    /// Raise the thread's priority to nice -20.
    pub raise_priority: bool,
}

/// What the scheduler granted one side, and how to undo it.
#[derive(Debug)]
pub struct SchedulingGuard {
    previous_affinity: Option<libc::cpu_set_t>,
    previous_nice: Option<libc::c_int>,
    /// Human-readable: what took effect.
    pub granted: String,
}

impl SchedulingGuard {
    /// Applies `request` to the calling thread.
    pub fn apply(request: SchedulingRequest) -> Self {
        let mut granted = Vec::new();
        let previous_affinity = request.cpu.and_then(pin_to);
        if let (Some(cpu), Some(_)) = (request.cpu, &previous_affinity) {
            granted.push(format!("pinned to CPU {cpu}"));
        }
        let previous_nice = if request.raise_priority {
            set_nice(-20)
        } else {
            None
        };
        if previous_nice.is_some() {
            granted.push("nice -20".to_owned());
        }
        Self {
            previous_affinity,
            previous_nice,
            granted: if granted.is_empty() {
                "default scheduling".to_owned()
            } else {
                granted.join(", ")
            },
        }
    }
}

impl Drop for SchedulingGuard {
    fn drop(&mut self) {
        if let Some(set) = &self.previous_affinity {
            // SAFETY: `set` is a valid cpu_set_t read by sched_getaffinity.
            unsafe {
                libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), set);
            }
        }
        if let Some(nice) = self.previous_nice {
            let _ = set_nice(nice);
        }
    }
}

/// Pins the calling thread to `cpu`; returns its previous affinity.
fn pin_to(cpu: usize) -> Option<libc::cpu_set_t> {
    // SAFETY: cpu_set_t is plain data; the calls read or write only the sets
    // passed, for the calling thread (pid 0).
    unsafe {
        let mut previous: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, size_of::<libc::cpu_set_t>(), &mut previous) != 0 {
            return None;
        }
        if !libc::CPU_ISSET(cpu, &previous) {
            return None;
        }
        let mut only: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_ZERO(&mut only);
        libc::CPU_SET(cpu, &mut only);
        if libc::sched_setaffinity(0, size_of::<libc::cpu_set_t>(), &only) != 0 {
            return None;
        }
        Some(previous)
    }
}

/// Sets the calling thread's nice value; returns the previous one.
fn set_nice(nice: libc::c_int) -> Option<libc::c_int> {
    // SAFETY: plain integer syscalls on the calling thread (Linux applies
    // PRIO_PROCESS with a thread id to that thread only).
    unsafe {
        let tid = libc::gettid() as libc::id_t;
        *libc::__errno_location() = 0;
        let previous = libc::getpriority(libc::PRIO_PROCESS, tid);
        if previous == -1 && *libc::__errno_location() != 0 {
            return None;
        }
        if libc::setpriority(libc::PRIO_PROCESS, tid, nice) != 0 {
            return None;
        }
        Some(previous)
    }
}

/// The requests for the sender and the receiver: different CPUs when there
/// are at least two.
pub fn requests(pin: bool, raise_priority: bool) -> (SchedulingRequest, SchedulingRequest) {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let pinned = pin && cpus >= 2;
    let available: Vec<usize> = if pinned { allowed_cpus() } else { Vec::new() };
    let (sender_cpu, receiver_cpu) = match available.as_slice() {
        [a, b, ..] => (Some(*a), Some(*b)),
        _ => (None, None),
    };
    (
        SchedulingRequest {
            cpu: sender_cpu,
            raise_priority,
        },
        SchedulingRequest {
            cpu: receiver_cpu,
            raise_priority,
        },
    )
}

fn allowed_cpus() -> Vec<usize> {
    // SAFETY: as in `pin_to`.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&cpu| libc::CPU_ISSET(cpu, &set))
            .collect()
    }
}
