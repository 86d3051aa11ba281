//! `sim-proc`: run, plot and benchmark the simulated Ant.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use sim_proc::{Damage, Environment, Genes, bench, execute, plot};

#[derive(Parser, Debug)]
#[command(
    name = "sim-proc",
    version,
    about = "The Ant robot in rapier3d: execute gaits, plot them, benchmark the simulator"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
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
        env: EnvArgs,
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
        env: EnvArgs,
    },
    /// Measure simulation throughput on one core and on all cores.
    Bench {
        /// Executions (4 s each) per measurement on each thread.
        #[arg(long, default_value_t = 20)]
        executions: usize,
        /// Repetitions; the median is reported.
        #[arg(long, default_value_t = 5)]
        repeats: usize,
    },
}

#[derive(Args, Debug, Clone)]
struct EnvArgs {
    /// Ground friction coefficient.
    #[arg(long, default_value_t = sim_proc::environment::DEFAULT_FRICTION)]
    friction: f64,
    /// Torque scale (payload): multiplies every motor's torque.
    #[arg(long, default_value_t = sim_proc::environment::DEFAULT_TORQUE_SCALE)]
    torque: f64,
    /// Damage: intact or leg1..leg4 (that knee held at 30 deg).
    #[arg(long, default_value = "intact")]
    damage: Damage,
    /// Std (rad) of the per-step motor-target noise; 0 for none.
    #[arg(long, default_value_t = sim_proc::environment::DEFAULT_PERTURBATION)]
    perturbation: f64,
    /// Seed of the perturbation.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

impl EnvArgs {
    fn environment(&self) -> Result<Environment> {
        let env = Environment::default()
            .with_friction(self.friction)
            .with_torque_scale(self.torque)
            .with_damage(self.damage)
            .with_perturbation(self.perturbation);
        env.validate()?;
        Ok(env)
    }
}

fn main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Execute {
            genes,
            random,
            hold,
            env,
            trajectory,
        } => {
            let genes = match (genes, random, hold) {
                (Some(values), _, _) => Genes::from_slice(&values)?,
                (None, Some(seed), _) => sim_proc::random_genes(seed),
                (None, None, true) => Genes::hold(),
                (None, None, false) => anyhow::bail!("give --genes, --random SEED or --hold"),
            };
            let environment = env.environment()?;
            let e = execute(&genes, &environment, env.seed)?;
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
        Command::Plot {
            gaits,
            gait_seed,
            out,
            env,
        } => {
            let environment = env.environment()?;
            let genes: Vec<Genes> = (0..gaits)
                .map(|i| sim_proc::random_genes(gait_seed.wrapping_add(i as u64)))
                .collect();
            plot::plot_gaits(&genes, &environment, env.seed, &out)
                .with_context(|| format!("plotting to {}", out.display()))?;
            println!("wrote {}", out.display());
        }
        Command::Bench {
            executions,
            repeats,
        } => bench::run(executions, repeats)?,
    }
    Ok(())
}
