//! CPU placement of the pipeline's processes and threads (Linux
//! `sched_setaffinity`; no-ops elsewhere). The supervisor decides the
//! placement; a process applies what it is told to its own helper threads.

/// The CPUs this process may run on.
#[cfg(target_os = "linux")]
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: cpu_set_t is plain data; sched_getaffinity writes only `set`.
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

/// The CPUs this process may run on (unknown off Linux: no pinning).
#[cfg(not(target_os = "linux"))]
pub fn allowed_cpus() -> Vec<usize> {
    Vec::new()
}

/// Restricts process `pid` to `cpus`; nothing if empty. `pid` 0 is the
/// calling thread (Linux affinity is per thread; a process's threads
/// started after inherit it).
#[cfg(target_os = "linux")]
pub fn pin(pid: u32, cpus: &[usize]) -> std::io::Result<()> {
    if cpus.is_empty() {
        return Ok(());
    }
    if cpus.iter().any(|&c| c >= libc::CPU_SETSIZE as usize) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("CPU numbers must be below {}", libc::CPU_SETSIZE),
        ));
    }
    // SAFETY: as above; sched_setaffinity reads only `set`.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_ZERO(&mut set);
        for &cpu in cpus {
            libc::CPU_SET(cpu, &mut set);
        }
        let pid = libc::pid_t::try_from(pid).map_err(|_| std::io::ErrorKind::InvalidInput)?;
        if libc::sched_setaffinity(pid, size_of::<libc::cpu_set_t>(), &set) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// No pinning off Linux.
#[cfg(not(target_os = "linux"))]
pub fn pin(_pid: u32, _cpus: &[usize]) -> std::io::Result<()> {
    Ok(())
}

/// Lowers the calling thread's scheduling priority to `nice` (0 normal, 19
/// lowest). On Linux the nice value is per thread and the threads it starts
/// afterwards inherit it, so analysis work (the archive's clustering) can
/// yield to the robots' control loops without slowing the thread that
/// answers their uploads.
#[cfg(target_os = "linux")]
pub fn lower_this_thread(nice: i32) -> std::io::Result<()> {
    // SAFETY: gettid and setpriority take and return plain integers.
    unsafe {
        let tid = libc::gettid();
        let who = libc::id_t::try_from(tid).map_err(|_| std::io::ErrorKind::InvalidInput)?;
        if libc::setpriority(libc::PRIO_PROCESS, who, nice) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
}

/// No priorities off Linux.
#[cfg(not(target_os = "linux"))]
pub fn lower_this_thread(_nice: i32) -> std::io::Result<()> {
    Ok(())
}
