//! `colearn adapt`: one episode's interactions, read from an archive's CSV
//! export, fed to a learner as the learner process is fed them, and its
//! predictions after each one written out. The Python package's tests
//! compare their own predictions with these (the same code behind both).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use learner_proc::{Interaction, Learner, Model};

/// The options of `colearn adapt`.
#[derive(clap::Args, Debug)]
pub struct AdaptArgs {
    /// The offline directory (its kept repertoire; a mixture's basis and
    /// priors).
    #[arg(long, value_name = "DIR")]
    pub offline: PathBuf,
    /// The learner: rte, dpmm-xy or dpmm-arc (a mixture needs --system).
    #[arg(long, value_enum, default_value = "rte")]
    pub model: Model,
    /// The adaptation system a mixture mixes over.
    #[arg(long, value_name = "FILE.sys")]
    pub system: Option<PathBuf>,
    /// Interactions as `archive-proc export` writes them
    /// (episode,robot,index,gait,dx,dy,yaw,v,omega,phi,collided).
    #[arg(long, value_name = "FILE.csv")]
    pub interactions: PathBuf,
    /// The episode to adapt to (its 32 hex digits); default: the file's
    /// first.
    #[arg(long, value_name = "HEX")]
    pub episode: Option<String>,
    /// Episode capacity of the learner.
    #[arg(long, default_value_t = sim_proc::world::DEFAULT_MAX_STEPS)]
    pub capacity: usize,
    /// Where the predictions go: step,gait,mean_dx,mean_dy,var_dx,var_dy,
    /// one row per gait after each interaction (step 0: before any), in
    /// Rust's shortest round-trip form.
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
    /// Where a mixture's weights go: step,weights... (one column per
    /// cluster, then the new situation's).
    #[arg(long, value_name = "FILE.csv")]
    pub weights: Option<PathBuf>,
    /// Also time the episode this many times over (reset, then every
    /// interaction learned): the median time of one step (observe, and
    /// the table's predictions read), for the Python binding's overhead
    /// (python/benchmarks/step_time.py).
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub time_repeats: usize,
}

/// One row of an export: the episode it belongs to and the interaction.
fn parse_row(line: &str, number: usize) -> Result<(String, usize, Interaction)> {
    let f: Vec<&str> = line.trim_end().split(',').collect();
    if f.len() != 11 {
        bail!("line {number}: {} fields, the export has 11", f.len());
    }
    let num = |k: usize| -> Result<f64> {
        f[k].parse()
            .with_context(|| format!("line {number}: field {} is not a number", k + 1))
    };
    let gait: usize = f[3]
        .parse()
        .with_context(|| format!("line {number}: gait {:?}", f[3]))?;
    let index: usize = f[2]
        .parse()
        .with_context(|| format!("line {number}: index {:?}", f[2]))?;
    // As `LearnerNode` makes it from the simulator's message.
    let interaction = Interaction::with_arc(
        gait,
        [num(4)?, num(5)?],
        dynamics::ArcParams::new(num(7)?, num(8)?, num(9)?),
    );
    Ok((f[0].to_owned(), index, interaction))
}

/// The interactions of `episode` (or of the first one) in `path`, in
/// index order.
pub fn read_episode(path: &Path, episode: Option<&str>) -> Result<(String, Vec<Interaction>)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    match lines.next() {
        Some(h) if h.trim_end() == archive_proc::export::CSV_HEADER => {}
        _ => bail!(
            "{}: not an archive export (its header is {})",
            path.display(),
            archive_proc::export::CSV_HEADER
        ),
    }
    let mut chosen: Option<String> = episode.map(str::to_owned);
    let mut rows = Vec::new();
    for (k, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let (id, index, interaction) = parse_row(line, k + 2)?;
        let wanted = chosen.get_or_insert_with(|| id.clone());
        if *wanted == id {
            rows.push((index, interaction));
        }
    }
    let Some(id) = chosen.filter(|_| !rows.is_empty()) else {
        bail!(
            "{}: no interactions{}",
            path.display(),
            episode.map_or(String::new(), |e| format!(" of episode {e}"))
        );
    };
    rows.sort_by_key(|(index, _)| *index);
    Ok((id, rows.into_iter().map(|(_, i)| i).collect()))
}

/// The learner `args` ask for, as the learner process builds it.
fn learner(args: &AdaptArgs) -> Result<Box<dyn Learner + Send>> {
    let paths = dynamics::OfflinePaths::in_dir(&args.offline);
    let kept = dynamics::Repertoire::load(&paths.kept)
        .with_context(|| format!("reading {}", paths.kept.display()))?;
    Ok(match args.model {
        Model::DpmmXy | Model::DpmmArc => {
            let system = args
                .system
                .as_ref()
                .with_context(|| format!("{} needs --system", args.model.name()))?;
            let inputs = learner_proc::MixtureInputs {
                system: dynamics::artifact::load(system)
                    .with_context(|| format!("reading {}", system.display()))?,
                context: learner_proc::MixtureContext::load(&args.offline)?,
            };
            args.model
                .learner_with(&kept, args.capacity, Some(&inputs))?
        }
        model => model.learner(&kept, args.capacity)?,
    })
}

/// Runs `colearn adapt`.
pub fn run(args: &AdaptArgs) -> Result<()> {
    let (id, interactions) = read_episode(&args.interactions, args.episode.as_deref())?;
    let mut learner = learner(args)?;
    let mut out = std::io::BufWriter::new(
        std::fs::File::create(&args.out)
            .with_context(|| format!("creating {}", args.out.display()))?,
    );
    writeln!(out, "step,gait,mean_dx,mean_dy,var_dx,var_dy")?;
    let mut weights = match &args.weights {
        Some(p) => Some(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?,
        )),
        None => None,
    };
    let mut write = |step: usize, learner: &dyn Learner| -> Result<()> {
        let t = learner.predictions();
        for (g, (m, v)) in t.mean.iter().zip(&t.variance).enumerate() {
            writeln!(out, "{step},{g},{},{},{},{}", m[0], m[1], v[0], v[1])?;
        }
        if let Some(w) = weights.as_mut() {
            let row: Vec<String> = t.weights.iter().map(f64::to_string).collect();
            writeln!(w, "{step},{}", row.join(","))?;
        }
        Ok(())
    };
    write(0, learner.as_ref())?;
    for (k, interaction) in interactions.iter().enumerate() {
        // As `LearnerNode`: a refused interaction is logged and the step
        // counts as taken, with the table as it was.
        if let Err(e) = learner.observe(interaction) {
            tracing::warn!("could not learn interaction {k} of episode {id}: {e}");
            eprintln!("adapt: interaction {k} refused: {e}");
        }
        write(k + 1, learner.as_ref())?;
    }
    out.flush()?;
    if let Some(w) = weights.as_mut() {
        w.flush()?;
    }
    if args.time_repeats > 0 {
        let mut steps = Vec::with_capacity(args.time_repeats * interactions.len());
        for _ in 0..args.time_repeats {
            learner.reset();
            for interaction in &interactions {
                let start = std::time::Instant::now();
                // Refused ones were reported above; they are timed too.
                let _ = std::hint::black_box(learner.observe(interaction));
                std::hint::black_box(learner.predictions());
                steps.push(start.elapsed().as_secs_f64());
            }
        }
        steps.sort_by(f64::total_cmp);
        println!(
            "adapt: step (observe + table) median {:.2} us over {} steps",
            steps[steps.len() / 2] * 1e6,
            steps.len()
        );
    }
    println!(
        "adapt: {} to episode {id}'s {} interactions; predictions in {}",
        learner.name(),
        interactions.len(),
        args.out.display()
    );
    Ok(())
}
