//! Measures one hop of every live-pipeline message over iceoryx2 and over the
//! Unix-socket + postcard baseline, and prints the table.
//!
//! `cargo run --release -p ipc-bench --example ipc_bench [-- OPTIONS]`
//!
//! Options: `--quick` (few samples), `--thread` (receiver in a thread, not a
//! second process), `--no-pin` (do not pin sender and receiver to CPUs),
//! `--no-priority` (do not raise them to nice -20), `--realtime` (run them
//! under SCHED_FIFO).

fn main() -> anyhow::Result<()> {
    let has = |flag: &str| std::env::args().any(|a| a == flag);
    let mut config = if has("--quick") {
        ipc_bench::BenchConfig::quick()
    } else {
        ipc_bench::BenchConfig::standard()
    };
    if has("--thread") {
        config.receiver = ipc_bench::ReceiverKind::Thread;
    }
    if has("--no-pin") {
        config.pin_cpus = false;
    }
    if has("--no-priority") {
        config.raise_priority = false;
    }
    if has("--realtime") {
        config.realtime = true;
    }
    let report = ipc_bench::run(&config)?;
    print!("{report}");
    Ok(())
}
