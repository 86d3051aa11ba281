//! Optional protection of the measured threads from the rest of the machine:
//! the sender and the receiver pinned to different CPUs, their nice value
//! raised to -20, or (real time) SCHED_FIFO. All are best effort (pinning
//! needs two CPUs, priorities need CAP_SYS_NICE) and undone when the run
//! ends; what took effect is reported, so figures are never presented as
//! protected when they were not.

use serde::{Deserialize, Serialize};

/// What to ask of the scheduler for one side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SchedulingRequest {
    /// Pin the thread to this CPU.
    pub cpu: Option<usize>,
    /// Raise the thread's priority to nice -20.
    pub raise_priority: bool,
    /// Run the thread under SCHED_FIFO (priority [`FIFO_PRIORITY`]).
    pub realtime: bool,
}

/// The SCHED_FIFO priority of a real-time run: low among real-time tasks,
/// above every normal one.
pub const FIFO_PRIORITY: libc::c_int = 10;

/// What the scheduler granted one side, and how to undo it.
#[derive(Debug)]
pub struct SchedulingGuard {
    previous_affinity: Option<libc::cpu_set_t>,
    previous_nice: Option<libc::c_int>,
    previous_policy: Option<(libc::c_int, libc::sched_param)>,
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
        let previous_policy = if request.realtime { set_fifo() } else { None };
        if previous_policy.is_some() {
            granted.push(format!("SCHED_FIFO {FIFO_PRIORITY}"));
        }
        Self {
            previous_affinity,
            previous_nice,
            previous_policy,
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
        if let Some((policy, param)) = &self.previous_policy {
            // SAFETY: restores what sched_getscheduler/getparam returned.
            unsafe {
                libc::sched_setscheduler(0, *policy, param);
            }
        }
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

/// Puts the calling thread under SCHED_FIFO; returns its previous policy.
fn set_fifo() -> Option<(libc::c_int, libc::sched_param)> {
    // SAFETY: sched_param is plain data; the calls act on the calling thread
    // (pid 0) only.
    unsafe {
        let policy = libc::sched_getscheduler(0);
        let mut param: libc::sched_param = std::mem::zeroed();
        if policy < 0 || libc::sched_getparam(0, &mut param) != 0 {
            return None;
        }
        let fifo = libc::sched_param {
            sched_priority: FIFO_PRIORITY,
        };
        if libc::sched_setscheduler(0, libc::SCHED_FIFO, &fifo) != 0 {
            return None;
        }
        Some((policy, param))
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
pub fn requests(
    pin: bool,
    raise_priority: bool,
    realtime: bool,
) -> (SchedulingRequest, SchedulingRequest) {
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let pinned = pin && cpus >= 2;
    let available: Vec<usize> = if pinned {
        ipc_ports::cpu::allowed_cpus()
    } else {
        Vec::new()
    };
    let (sender_cpu, receiver_cpu) = match available.as_slice() {
        [a, b, ..] => (Some(*a), Some(*b)),
        _ => (None, None),
    };
    (
        SchedulingRequest {
            cpu: sender_cpu,
            raise_priority,
            realtime,
        },
        SchedulingRequest {
            cpu: receiver_cpu,
            raise_priority,
            realtime,
        },
    )
}
