//! The robot's and the offline chain's tools: execute or plot gaits, build
//! a repertoire by MAP-Elites, inspect it, run one offline stage, and time
//! the simulator. They were `sim-proc`'s subcommands; the simulator process
//! now only serves (`sim-proc serve`), and forwards these old spellings
//! here for one release.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use dynamics::Repertoire;
use map_elites::{self, MapElitesConfig, Preset, RunOptions};
use robot::Genes;
use sim_proc::cli::EnvironmentArgs;

#[derive(Subcommand, Debug)]
pub enum Tool {
    /// Execute one gait for 4 s and print its outcome.
    Execute {
        /// 24 comma-separated genes in [0, 1] (leg-major: hip a,p,d then knee a,p,d).
        #[arg(long, value_delimiter = ',', conflicts_with_all = ["random", "hold"])]
        genes: Option<Vec<f64>>,
        /// Use random genes drawn from this seed instead.
        #[arg(long)]
        random: Option<u64>,
        /// Hold every joint at mid-range (amplitude 0).
        #[arg(long)]
        hold: bool,
        #[command(flatten)]
        env: EnvironmentArgs,
        /// Print the trajectory samples too.
        #[arg(long)]
        trajectory: bool,
    },
    /// Draw the top-view trajectories of a few gaits as a PNG.
    Plot {
        /// How many random gaits to draw.
        #[arg(long, default_value_t = 6)]
        gaits: usize,
        /// Seed of the random gaits.
        #[arg(long, default_value_t = 7)]
        gait_seed: u64,
        /// Output PNG.
        #[arg(long, default_value = "ant.png")]
        out: PathBuf,
        #[command(flatten)]
        env: EnvironmentArgs,
    },
    /// Build a gait repertoire by MAP-Elites (Algorithm 1 with Algorithm 3's crossover).
    #[command(name = "map-elites")]
    MapElites(MapElitesArgs),
    /// Summarise a repertoire file, or export it as CSV or as a PNG like Fig. 7.
    Repertoire {
        /// The repertoire file.
        file: PathBuf,
        /// Write one CSV row per gait here.
        #[arg(long)]
        csv: Option<PathBuf>,
        /// Draw the cells coloured by fitness here.
        #[arg(long)]
        png: Option<PathBuf>,
    },
    /// Offline stage 1: measure every gait's deployment baseline (the mean
    /// of K perturbed executions in the default environment); upgrades a
    /// repertoire of format 1.
    Baseline(offline::cli::BaselineArgs),
    /// Offline stage 2: every gait in the basis environments (5 damage
    /// states x random friction and torque); resumable.
    Distortions(offline::cli::DistortionsArgs),
    /// Offline stage 3: the distortion basis (SVD, arc refinement, elbow),
    /// the error filter, the kept repertoire and the gaits' coordinates.
    Basis(offline::cli::BasisArgs),
    /// Offline stage 4: the prior samples (GP fits in random environments)
    /// and their held-out test.
    Priors(offline::cli::PriorsArgs),
}

/// `colearn bench sim`: simulation throughput on one core and on all cores.
#[derive(Args, Debug)]
pub struct SimBenchArgs {
    /// Executions (4 s each) per measurement on each thread.
    #[arg(long, default_value_t = 20)]
    pub executions: usize,
    /// Repetitions; the median is reported.
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Also run MuJoCo's own Ant (colearn/bench/ant.xml) on the
    /// same gaits in the same run and print the ratio.
    #[arg(long, value_name = "mujoco")]
    pub compare: Option<Peer>,
    /// The Python with the `mujoco` package (for --compare mujoco).
    #[arg(long, default_value = "python3")]
    pub python: PathBuf,
    /// Also time these multibody algorithms on one core, in the same
    /// run (the vendored rapier's: dense is rapier 0.36.1's, ancestors,
    /// sparse and explicit the patch's stages 1, 2 and 3, explicit the
    /// calibrated one; vendor/README.md).
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "dense,ancestors,sparse,explicit"
    )]
    pub multibody: Vec<Multibody>,
}

/// A multibody algorithm of the vendored rapier (`--multibody`).
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Multibody {
    /// rapier 0.36.1's dense mass matrix and LU.
    Dense,
    /// Stage 1: the same arithmetic over each link's ancestors, no allocation.
    Ancestors,
    /// Stage 2: composite rigid body and a tree factorisation.
    Sparse,
    /// Stage 3: stage 2 with explicit gyroscopic and Coriolis forces (the
    /// robot's since 2026-12-25).
    Explicit,
}

impl From<Multibody> for robot::MultibodyAlgorithm {
    fn from(m: Multibody) -> Self {
        match m {
            Multibody::Dense => Self::Dense,
            Multibody::Ancestors => Self::DenseAncestors,
            Multibody::Sparse => Self::SparseTree,
            Multibody::Explicit => Self::SparseTreeExplicit,
        }
    }
}

/// A simulator to compare with.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum Peer {
    /// MuJoCo, through its Python package.
    Mujoco,
}

#[derive(Args, Debug)]
pub struct MapElitesArgs {
    /// quick: a useful repertoire in minutes; paper: 4000 iterations of 128 (hours).
    #[arg(long, value_enum, default_value = "quick")]
    preset: Preset,
    /// Where to write the repertoire.
    #[arg(long)]
    out: PathBuf,
    /// Continue from the checkpoint beside OUT if there is one.
    #[arg(long)]
    resume: bool,
    /// Seed of the run.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Override the preset's iterations.
    #[arg(long)]
    iterations: Option<usize>,
    /// Override the preset's initial random population.
    #[arg(long)]
    initial: Option<usize>,
    /// Override the offspring per iteration (paper: 128).
    #[arg(long)]
    offspring: Option<usize>,
    /// Override the parents per iteration (paper: 8).
    #[arg(long)]
    parents: Option<usize>,
    /// Evaluation threads (default: all cores). The result does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Write a checkpoint every N iterations (0: never).
    #[arg(long, default_value_t = 10)]
    checkpoint_every: usize,
    /// Perturbed executions per gait of the deployment baseline measured
    /// when the run completes (issue 12: 8). At least 1: a baseline is a
    /// measurement, and the repertoire is not usable without one.
    #[arg(long, default_value_t = dynamics::BASELINE_EVALUATIONS,
          value_parser = clap::value_parser!(u32).range(1..))]
    baseline_evaluations: u32,
}

/// Runs one tool.
pub fn run(tool: Tool) -> Result<()> {
    match tool {
        Tool::Execute {
            genes,
            random,
            hold,
            env,
            trajectory,
        } => {
            let genes = match (genes, random, hold) {
                (Some(values), _, _) => Genes::from_slice(&values)?,
                (None, Some(seed), _) => robot::random_genes(seed),
                (None, None, true) => Genes::hold(),
                (None, None, false) => anyhow::bail!("give --genes, --random SEED or --hold"),
            };
            let environment = env.environment()?;
            let e = robot::execute(&genes, &environment, env.seed)?;
            println!("environment   {environment}");
            println!(
                "genes         {}",
                genes
                    .values()
                    .iter()
                    .map(|g| format!("{g:.4}"))
                    .collect::<Vec<_>>()
                    .join(",")
            );
            println!(
                "displacement  dx {:.4} dy {:.4} (|d| {:.4})",
                e.displacement[0],
                e.displacement[1],
                e.displacement[0].hypot(e.displacement[1])
            );
            println!("yaw change    {:.2} deg", e.yaw_change.to_degrees());
            println!("lifespan      {} / {} steps", e.lifespan, e.steps);
            println!("electrical    {:.3}", e.electrical_cost);
            if trajectory {
                for p in &e.trajectory {
                    println!("  t {:.2} x {:.4} y {:.4}", p.t, p.x, p.y);
                }
            }
        }
        Tool::Plot {
            gaits,
            gait_seed,
            out,
            env,
        } => {
            let environment = env.environment()?;
            let genes: Vec<Genes> = (0..gaits)
                .map(|i| robot::random_genes(gait_seed.wrapping_add(i as u64)))
                .collect();
            crate::gait_plot::plot_gaits(&genes, &environment, env.seed, &out)
                .with_context(|| format!("plotting to {}", out.display()))?;
            println!("wrote {}", out.display());
        }
        Tool::MapElites(args) => map_elites(args)?,
        Tool::Baseline(args) => offline::cli::baseline(&args)?,
        Tool::Distortions(args) => offline::cli::distortions(&args)?,
        Tool::Basis(args) => offline::cli::basis(&args)?,
        Tool::Priors(args) => offline::cli::priors(&args)?,
        Tool::Repertoire { file, csv, png } => {
            // A fresh MAP-Elites repertoire has no baselines yet; summing it
            // up and drawing it need none.
            let repertoire = Repertoire::load_unmeasured(&file)?;
            println!("{}", repertoire.summary());
            if let Some(csv) = csv {
                repertoire
                    .save_csv(&csv)
                    .with_context(|| format!("writing {}", csv.display()))?;
                println!("wrote {}", csv.display());
            }
            if let Some(png) = png {
                let title = format!(
                    "{} gaits in {} of {} cells",
                    repertoire.len(),
                    repertoire.filled_cells(),
                    repertoire.grid().cell_count()
                );
                map_elites::repertoire_plot::plot_repertoire(&repertoire, &title, &png)
                    .with_context(|| format!("plotting to {}", png.display()))?;
                println!("wrote {}", png.display());
            }
        }
    }
    Ok(())
}

fn map_elites(args: MapElitesArgs) -> Result<()> {
    let mut config = MapElitesConfig::preset(args.preset, args.seed);
    if let Some(n) = args.iterations {
        config.iterations = n;
    }
    if let Some(n) = args.initial {
        config.initial_population = n;
    }
    if let Some(n) = args.offspring {
        config.offspring = n;
    }
    if let Some(n) = args.parents {
        config.parents = n;
    }
    let checkpoint = map_elites::default_checkpoint_path(&args.out);
    let mut options = RunOptions {
        checkpoint_every: args.checkpoint_every,
        checkpoint: Some(checkpoint.clone()),
        resume: args.resume,
        ..RunOptions::default()
    };
    if let Some(t) = args.threads {
        options.threads = t;
    }
    if args.resume && checkpoint.exists() {
        eprintln!("resuming from {}", checkpoint.display());
    } else if args.resume {
        eprintln!("no checkpoint at {}: starting afresh", checkpoint.display());
    }
    eprintln!(
        "MAP-Elites: {} initial + {} iterations x {} offspring from {} parents, seed {}, {} threads",
        config.initial_population,
        config.iterations,
        config.offspring,
        config.parents,
        config.seed,
        options.threads
    );
    let bar = progress::Progress::new("map-elites", "it", config.iterations as u64);
    let started = std::time::Instant::now();
    let outcome = map_elites::run(&config, &options, |p| {
        bar.set_position(p.iteration as u64);
        bar.set_message(format!(
            "cells {} QD {:.0} evals {} ({:.1}/s)",
            p.filled, p.qd_score, p.evaluations, p.evaluations_per_second
        ));
    })?;
    bar.finish();
    let elapsed = started.elapsed().as_secs_f64();
    outcome
        .repertoire
        .save(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    if outcome.complete && checkpoint.exists() {
        // The run is done; its checkpoint would only confuse a later --resume.
        std::fs::remove_file(&checkpoint)
            .with_context(|| format!("removing {}", checkpoint.display()))?;
    }
    if outcome.complete {
        // Every model reads the deployment baseline, not the noise-free
        // MAP-Elites draw: measure it before anyone uses the repertoire.
        let mut settings =
            offline::OfflineSettings::preset(offline::Preset::Paper, args.seed, options.threads);
        settings.baseline_evaluations = args.baseline_evaluations;
        offline::chain::baseline_stage(
            &mut progress::Stages::unrecorded("map-elites", 1),
            &args.out,
            &args.out,
            &settings,
        )?;
    } else {
        eprintln!(
            "the run stopped early: {} has no baselines yet (`{}`)",
            args.out.display(),
            dynamics::UPGRADE_COMMAND
        );
    }
    println!("{}", outcome.repertoire.summary());
    println!(
        "{} iterations, {} evaluations ({} failed) in {elapsed:.1} s; wrote {}",
        outcome.iterations_done,
        outcome.evaluations,
        outcome.failed_evaluations,
        args.out.display()
    );
    Ok(())
}

/// Runs `colearn bench sim`.
pub fn bench_sim(args: SimBenchArgs) -> Result<()> {
    let peer = args
        .compare
        .map(|Peer::Mujoco| crate::sim_bench::MujocoPeer::beside_the_crate(args.python));
    let algorithms: Vec<_> = args.multibody.into_iter().map(Into::into).collect();
    crate::sim_bench::run(args.executions, args.repeats, peer.as_ref(), &algorithms)
}
