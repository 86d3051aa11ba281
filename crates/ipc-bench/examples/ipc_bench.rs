//! Measures one hop of every live-pipeline message over iceoryx2 and over the
//! Unix-socket + postcard baseline, and prints the table.
//!
//! `cargo run --release -p ipc-bench --example ipc_bench [-- --quick]`

fn main() -> anyhow::Result<()> {
    let quick = std::env::args().any(|a| a == "--quick");
    let config = if quick {
        ipc_bench::BenchConfig::quick()
    } else {
        ipc_bench::BenchConfig::standard()
    };
    let report = ipc_bench::run(&config)?;
    print!("{report}");
    Ok(())
}
