//! `colearn bench sim`: simulation throughput on one core and on all cores, and
//! optionally MuJoCo's own Ant on the same gaits in the same run
//! (`bench/mujoco_bench.py`, `bench/ant.xml` beside this crate).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use dynamics::stats::median;

use robot::MultibodyAlgorithm;

use robot::Environment;
use robot::Genes;
use robot::execute::{EXECUTION_STEPS, ExecutionConfig, execute_with};
use robot::simulation::{AntSimulation, SolverSettings};

/// The gaits of one measurement: random genes from consecutive seeds.
fn gaits(executions: usize, first_seed: u64) -> Vec<Genes> {
    (0..executions)
        .map(|i| robot::random_genes(first_seed + i as u64))
        .collect()
}

/// Runs `executions` random gaits on one thread with the multibody built by
/// `algorithm`; returns steps per second.
fn one_thread(executions: usize, first_seed: u64, algorithm: MultibodyAlgorithm) -> Result<f64> {
    let env = Environment::default();
    let genes = gaits(executions, first_seed);
    let config = ExecutionConfig {
        solver: SolverSettings {
            multibody: algorithm,
            ..SolverSettings::default()
        },
        ..ExecutionConfig::default()
    };
    let start = Instant::now();
    for (i, g) in genes.iter().enumerate() {
        std::hint::black_box(execute_with(&config, g, &env, i as u64, |_| {})?);
    }
    Ok((executions * EXECUTION_STEPS) as f64 / start.elapsed().as_secs_f64())
}

/// The MuJoCo peer to compare with.
#[derive(Clone, Debug)]
pub struct MujocoPeer {
    /// A Python with the `mujoco` package.
    pub python: PathBuf,
    /// `mujoco_bench.py`.
    pub script: PathBuf,
}

impl MujocoPeer {
    /// The script of this crate's `bench/` folder, run by `python`.
    pub fn beside_the_crate(python: PathBuf) -> Self {
        Self {
            python,
            script: Path::new(env!("CARGO_MANIFEST_DIR")).join("bench/mujoco_bench.py"),
        }
    }

    /// MuJoCo's single-thread steps per second (median of `repeats`) on
    /// `genes`, in the same robot: colearn's torque per action unit and
    /// friction (see `bench/README.md` for what the two models share).
    fn steps_per_second(&self, genes: &[Genes], repeats: usize) -> Result<f64> {
        if !self.script.exists() {
            bail!(
                "{} not found: --compare mujoco runs from a checkout of the repository",
                self.script.display()
            );
        }
        let input = serde_json::json!({
            "genes": genes.iter().map(|g| g.values().to_vec()).collect::<Vec<_>>(),
            "steps": EXECUTION_STEPS,
            "repeats": repeats,
            "torque_per_action": robot::simulation::TORQUE_PER_ACTION,
            "friction": robot::environment::DEFAULT_FRICTION,
        });
        let mut child = Command::new(&self.python)
            .arg(&self.script)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("cannot run {}", self.python.display()))?;
        child
            .stdin
            .take()
            .context("no stdin for the MuJoCo bench")?
            .write_all(input.to_string().as_bytes())?;
        let out = child.wait_with_output()?;
        match out.status.code() {
            Some(0) => {}
            Some(2) => bail!(
                "{} has no mujoco package; install it: python3 -m venv .venv && \
                 .venv/bin/pip install mujoco, then --python .venv/bin/python",
                self.python.display()
            ),
            _ => bail!(
                "the MuJoCo bench failed ({}); see its message above",
                out.status
            ),
        }
        let answer: serde_json::Value =
            serde_json::from_slice(&out.stdout).context("the MuJoCo bench printed no JSON line")?;
        if let Some(version) = answer["mujoco_version"].as_str() {
            println!("MuJoCo {version} ({})", self.python.display());
        }
        answer["steps_per_second_median"]
            .as_f64()
            .context("the MuJoCo bench's answer has no steps_per_second_median")
    }
}

/// Prints the throughput figures; the last line is `steps/s per core: N`
/// (the calibrated settings'). With `peer`, MuJoCo's Ant runs the one-core
/// measurement's gaits too, in the same run, and the ratio is printed.
/// `algorithms` are timed on one core too, in turn within each repeat, each
/// against the calibrated setting (the vendored rapier's patch stages).
pub fn run(
    executions: usize,
    repeats: usize,
    peer: Option<&MujocoPeer>,
    algorithms: &[MultibodyAlgorithm],
) -> Result<()> {
    let default = robot::simulation::MULTIBODY_ALGORITHM;
    let executions = executions.max(1);
    let repeats = repeats.max(1);
    let cores = parallel::default_threads();
    println!(
        "Ant, {EXECUTION_STEPS}-step executions of random gaits; {executions} executions per thread, median of {repeats}"
    );

    // World construction alone, to see what a step costs beyond it.
    let env = Environment::default();
    let build_us = median(
        &(0..repeats.max(5) * 20)
            .map(|i| {
                let g = robot::random_genes(i as u64);
                let t = Instant::now();
                std::hint::black_box(AntSimulation::new(&g, &env, 0)?);
                Ok(t.elapsed().as_secs_f64() * 1e6)
            })
            .collect::<Result<Vec<_>>>()?,
    )
    .expect("repeats >= 1, so there is a sample");

    // Interleaved, so that a slow moment of a shared machine hits every
    // algorithm alike.
    let mut per_algorithm = vec![Vec::new(); algorithms.len()];
    let mut singles = Vec::new();
    for r in 0..repeats {
        singles.push(one_thread(executions, 1000 * r as u64, default)?);
        for (a, &algorithm) in algorithms.iter().enumerate() {
            per_algorithm[a].push(one_thread(executions, 1000 * r as u64, algorithm)?);
        }
    }
    let single = median(&singles).expect("repeats >= 1, so there is a sample");
    let all = median(
        &(0..repeats)
            .map(|r| {
                let start = Instant::now();
                std::thread::scope(|s| {
                    let handles: Vec<_> = (0..cores)
                        .map(|c| {
                            s.spawn(move || {
                                one_thread(executions, 1000 * r as u64 + 100 * c as u64, default)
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
        "one core:                 {single:.0} steps/s ({:.1} executions/s), multibody {default:?}",
        single / EXECUTION_STEPS as f64
    );
    for (algorithm, figures) in algorithms.iter().zip(&per_algorithm) {
        let m = median(figures).expect("repeats >= 1, so there is a sample");
        println!(
            "one core, {:<15} {m:.0} steps/s, {:.2}x the calibrated setting",
            format!("{algorithm:?}:"),
            m / single
        );
    }
    println!(
        "all {cores} cores:              {all:.0} steps/s ({:.1} executions/s), {:.2}x one core",
        all / EXECUTION_STEPS as f64,
        all / single
    );
    if let Some(peer) = peer {
        // The gaits of the first one-core measurement, each run `repeats`
        // times; MuJoCo times its stepping only, colearn its whole execution.
        let mujoco = peer.steps_per_second(&gaits(executions, 0), repeats)?;
        println!(
            "MuJoCo, one core:         {mujoco:.0} steps/s; colearn / MuJoCo = {:.2}x",
            single / mujoco
        );
    }
    println!("steps/s per core: {}", single.round() as u64);
    Ok(())
}
