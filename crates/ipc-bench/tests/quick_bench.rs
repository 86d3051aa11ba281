//! Runs the quick benchmark end to end, the receiver in a second process
//! (this test binary re-executed: hence `harness = false`), and checks the
//! report is complete and finite. No timing is asserted: the machine is
//! shared.

use ipc_bench::{BenchConfig, MessageKind, Transport, Wake};

fn main() {
    let config = BenchConfig {
        samples: 30,
        table_samples: 10,
        warmup: 5,
        ..BenchConfig::quick()
    };
    let report = match ipc_bench::run(&config) {
        Ok(report) => report,
        Err(e) => {
            eprintln!("quick bench failed: {e:#}");
            std::process::exit(1);
        }
    };
    let text = report.to_string();
    let mut failures = Vec::new();
    if !report.is_complete() {
        failures.push("report incomplete".to_owned());
    }
    if report.cases.len() != config.kinds().len() * 4 {
        failures.push(format!("{} cases", report.cases.len()));
    }
    for case in &report.cases {
        if case.received != case.sent || case.invalid != 0 {
            failures.push(format!("{case:?}"));
        }
        // What the transport moved: at least the message, over iceoryx2
        // with iceoryx2's own header in the sample too.
        let least = match case.transport {
            Transport::Iceoryx2 => case.kind.shared_memory_bytes() + 1,
            Transport::UnixSocketPostcard => 5,
        };
        if (case.bytes as usize) < least {
            failures.push(format!("{} bytes: {case:?}", case.bytes));
        }
    }
    let table = MessageKind::PredictionTable { gaits: 10_000 };
    if report
        .case(table, Transport::Iceoryx2, Wake::Event)
        .is_none()
    {
        failures.push("no 10,000-gait event case".to_owned());
    }
    let summary: Vec<&str> = text.lines().rev().take(config.kinds().len()).collect();
    for kind in config.kinds() {
        let prefix = format!("{kind}: iceoryx2 p99 ");
        if !summary
            .iter()
            .any(|l| l.starts_with(&prefix) && l.ends_with(" us"))
        {
            failures.push(format!("no summary line for {kind}"));
        }
    }
    print!("{text}");
    if failures.is_empty() {
        println!("quick_bench: ok");
    } else {
        eprintln!("quick_bench FAILED: {failures:#?}");
        std::process::exit(1);
    }
}
