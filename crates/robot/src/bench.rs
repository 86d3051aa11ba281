//! `sim-proc bench`: simulation throughput on one core and on all cores.

use std::time::Instant;

use anyhow::Result;
use dynamics::stats::median;

use crate::controller::Genes;
use crate::environment::Environment;
use crate::execute::{EXECUTION_STEPS, execute};
use crate::simulation::AntSimulation;

/// Runs `executions` random gaits on one thread; returns steps per second.
fn one_thread(executions: usize, first_seed: u64) -> Result<f64> {
    let env = Environment::default();
    let genes: Vec<Genes> = (0..executions)
        .map(|i| crate::random_genes(first_seed + i as u64))
        .collect();
    let start = Instant::now();
    for (i, g) in genes.iter().enumerate() {
        std::hint::black_box(execute(g, &env, i as u64)?);
    }
    Ok((executions * EXECUTION_STEPS) as f64 / start.elapsed().as_secs_f64())
}

/// Prints the throughput figures; the last line is `steps/s per core: N`.
pub fn run(executions: usize, repeats: usize) -> Result<()> {
    let executions = executions.max(1);
    let repeats = repeats.max(1);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!(
        "Ant, {EXECUTION_STEPS}-step executions of random gaits; {executions} executions per thread, median of {repeats}"
    );

    // World construction alone, to see what a step costs beyond it.
    let env = Environment::default();
    let build_us = median(
        &(0..repeats.max(5) * 20)
            .map(|i| {
                let g = crate::random_genes(i as u64);
                let t = Instant::now();
                std::hint::black_box(AntSimulation::new(&g, &env, 0)?);
                Ok(t.elapsed().as_secs_f64() * 1e6)
            })
            .collect::<Result<Vec<_>>>()?,
    )
    .expect("repeats >= 1, so there is a sample");

    let single = median(
        &(0..repeats)
            .map(|r| one_thread(executions, 1000 * r as u64))
            .collect::<Result<Vec<_>>>()?,
    )
    .expect("repeats >= 1, so there is a sample");
    let all = median(
        &(0..repeats)
            .map(|r| {
                let start = Instant::now();
                std::thread::scope(|s| {
                    let handles: Vec<_> = (0..cores)
                        .map(|c| {
                            s.spawn(move || {
                                one_thread(executions, 1000 * r as u64 + 100 * c as u64)
                            })
                        })
                        .collect();
                    handles
                        .into_iter()
                        .map(|h| h.join().expect("bench thread panicked"))
                        .collect::<Result<Vec<_>>>()
                })?;
                Ok((cores * executions * EXECUTION_STEPS) as f64 / start.elapsed().as_secs_f64())
            })
            .collect::<Result<Vec<_>>>()?,
    )
    .expect("repeats >= 1, so there is a sample");
    println!("world construction:       {build_us:.1} us per execution (median)");
    println!(
        "one core:                 {single:.0} steps/s ({:.1} executions/s)",
        single / EXECUTION_STEPS as f64
    );
    println!(
        "all {cores} cores:              {all:.0} steps/s ({:.1} executions/s), {:.2}x one core",
        all / EXECUTION_STEPS as f64,
        all / single
    );
    println!("steps/s per core: {}", single.round() as u64);
    Ok(())
}
