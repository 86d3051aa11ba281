//! `colearn fleet`: robots that learn together. Each robot is its own
//! simulator, learner and planner processes (a [`live::run`] whose archive
//! is shared), all in one namespace with one `archive-proc serve` that
//! stores every upload at once and re-clusters off the upload path
//! (`archive_proc::recluster`'s rule), publishing each new adaptation
//! system; every learner takes the newest where its next episode starts.
//!
//! `--share off` runs the same robots, seeds and starts with an archive
//! each (its own namespace, its own re-clustering): a mixture over its own
//! past episodes only, RTE until it has one. Comparing the two is the gain
//! of sharing. This module owns the fleet's layout and its report; running
//! one robot is [`live`]'s, clustering the archive's.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result};
use dynamics::Representation;
use learner_proc::Model;
use offline::table1::{TABLE_I, TableIEnvironment};
use sim_proc::world::EpisodeRecord;

pub use crate::fleet_report::{csv, gain, on_off, plot, report, thirds};
use crate::live::{self, ArchiveChoice, Managed, MixtureFiles, PlacementChoice};

/// The first fleet robot's id: above Table I's robots (from
/// [`offline::table1::FIRST_ROBOT`], one per environment), whose episodes a
/// fleet's archive may hold, so the archive tells the fleet's robots apart.
pub const FIRST_ROBOT: u32 = offline::table1::FIRST_ROBOT + 100;

/// How long a fleet waits, by default, after its robots finish for the
/// archive's clustering to cover their uploads (seconds).
pub const FINAL_CLUSTERING_WAIT: f64 = 60.0;

/// Whether the robots share one archive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Share {
    /// One archive for the fleet.
    On,
    /// An archive per robot.
    Off,
    /// Both, one after the other, with the same seeds.
    Both,
}

/// The options of `colearn fleet`.
#[derive(clap::Args, Debug)]
pub struct FleetArgs {
    /// The offline directory (kept repertoire, basis, priors) every robot
    /// and the archive use.
    #[arg(long, value_name = "DIR")]
    pub offline: PathBuf,
    /// Robots.
    #[arg(long, default_value_t = 4)]
    pub robots: usize,
    /// Maze episodes per robot.
    #[arg(long, default_value_t = 6)]
    pub episodes: usize,
    /// The robots' environments, Table I's by name (env1 ... env4), given
    /// to robots in turn (several robots may share one).
    #[arg(long, value_delimiter = ',', default_value = "env1,env2,env3,env4")]
    pub envs: Vec<String>,
    /// Sharing on, off, or both.
    #[arg(long, value_enum, default_value = "both")]
    pub share: Share,
    /// With sharing on, the archive starts as a copy of this one (e.g.
    /// `colearn table1`'s): other robots' experience. Without it the fleet
    /// starts from nothing: RTE until the first clustering.
    #[arg(long, value_name = "DB")]
    pub archive: Option<PathBuf>,
    /// The robots' learner: dpmm-xy or dpmm-arc (the archive clusters in
    /// its representation).
    #[arg(long, value_enum, default_value = "dpmm-xy")]
    pub model: Model,
    /// New interactions that make a new clustering due.
    #[arg(long, default_value_t = dpmm::gibbs::LARGE_THRESHOLD as u64)]
    pub recluster_every: u64,
    /// Step budget per episode.
    #[arg(long, default_value_t = crate::episode::DEFAULT_MAX_STEPS)]
    pub max_steps: usize,
    /// Nice value of the archive's clustering (0 normal, 19 lowest).
    #[arg(long, default_value_t = archive_proc::recluster::CLUSTERING_NICE)]
    pub clustering_nice: i32,
    /// Fault injection: SIGKILL the archive this many seconds after the
    /// robots start (sharing on or off: every archive of the run).
    #[arg(long, value_name = "SECONDS")]
    pub kill_archive_after: Option<f64>,
    /// How long a killed archive stays down before it is started again.
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0)]
    pub archive_down: f64,
    /// Fault injection in one robot: SIGKILL ROLE (sim, learner or planner)
    /// of the first robot (id 201) after that many of its robot states, and
    /// restart it at once or after SECONDS; the other robots run on.
    /// Repeatable.
    #[arg(long, value_name = "ROLE@STATES[+SECONDS]")]
    pub kill_robot_process: Vec<live::Kill>,
    /// After the robots finish, wait up to this long for the archive's
    /// clustering to cover what they uploaded (its rule: no clustering due),
    /// so the report's last system is what the fleet learned.
    #[arg(long, value_name = "SECONDS", default_value_t = FINAL_CLUSTERING_WAIT)]
    pub final_clustering_wait: f64,
    /// Seeds of the starts, the perturbation and the clusterings,
    /// comma-separated: the fleet runs once per seed (both ways), and the
    /// report's means and the figure's spread are over robots and seeds.
    #[arg(long = "seed", value_delimiter = ',', default_value = "1")]
    pub seeds: Vec<u64>,
    /// Directory of the report and the figure; each way's robots' records
    /// and logs and its archives go to OUT/share-on and OUT/share-off, which
    /// a new run replaces.
    #[arg(long, default_value = "out/fleet")]
    pub out: PathBuf,
}

/// One robot's part in a fleet run.
#[derive(Clone, Debug)]
pub struct RobotRun {
    /// Where its records, logs and per-step timings are.
    pub dir: PathBuf,
    /// Its id.
    pub robot: u32,
    /// The seed of the fleet run it was in.
    pub seed: u64,
    /// Its environment (Table I's).
    pub environment: &'static str,
    /// Its episodes, in order.
    pub episodes: Vec<EpisodeRecord>,
    /// Per episode (in order), the adaptation-system version behind its
    /// tables (`None`: no system yet, RTE).
    pub versions: Vec<Option<u64>>,
    /// Its processes the supervisor restarted, as (role, robot states seen
    /// by then).
    pub restarts: Vec<(&'static str, usize)>,
}

/// The Table I environment named `name` (`env1` or `env 1`).
fn environment(name: &str) -> Result<&'static TableIEnvironment> {
    let wanted = name.replace(' ', "");
    TABLE_I
        .iter()
        .find(|e| e.name.replace(' ', "") == wanted)
        .with_context(|| format!("--envs: {name:?} is not one of Table I's env1 ... env4"))
}

/// The representation of a mixture model; other models have no place in a
/// fleet that learns together.
fn representation_of(model: Model) -> Result<Representation> {
    model.representation().with_context(|| {
        format!(
            "--model {}: a fleet's robots learn from the archive, so dpmm-xy or dpmm-arc",
            model.name()
        )
    })
}

/// Refuses a seed archive that holds another repertoire's episodes than the
/// robots' (`kept`): its episodes' gait indices would mean other gaits, and
/// the archive process would refuse to serve it.
fn refuse_foreign_archive(db: &Path, kept: &dynamics::Repertoire) -> Result<()> {
    let ours = dynamics::RepertoireId::of(kept);
    let held = archive_proc::Archive::open_existing(db)
        .and_then(|a| a.repertoire())
        .with_context(|| format!("--archive {}", db.display()))?;
    match held {
        Some(b) if b.id != ours => anyhow::bail!(
            "--archive {}: it holds repertoire {}'s episodes, but the robots run repertoire {ours} \
             (the offline directory's kept repertoire); an archive serves one repertoire",
            db.display(),
            b.id
        ),
        Some(b) if b.gaits.is_some_and(|g| g as usize != kept.len()) => anyhow::bail!(
            "--archive {}: it is bound to {} gaits, the robots' repertoire has {}",
            db.display(),
            b.gaits.unwrap_or(0),
            kept.len()
        ),
        _ => Ok(()),
    }
}

/// The archive process of `namespace` on `db`, re-clustering.
fn spawn_archive(
    args: &FleetArgs,
    representation: Representation,
    seed: u64,
    kept: &Path,
    db: &Path,
    namespace: &str,
    log: &Path,
) -> Result<Managed> {
    let bin = live::binaries_dir()?;
    let representation = archive_proc::cluster_report::short_name(representation);
    Managed::spawn(
        "archive",
        &bin.join("archive-proc"),
        &[
            live::archive_serve_args(db, kept, namespace),
            vec![
                "--offline".into(),
                args.offline.display().to_string(),
                "--representation".into(),
                representation.into(),
                "--recluster-every".into(),
                args.recluster_every.to_string(),
                "--seed".into(),
                seed.to_string(),
                "--clustering-nice".into(),
                args.clustering_nice.to_string(),
            ],
        ]
        .concat(),
        log,
        &[],
    )
}

/// What every seed and way of a fleet run shares, checked once before any
/// robot starts.
struct Plan {
    paths: dynamics::OfflinePaths,
    gaits: usize,
    envs: Vec<&'static TableIEnvironment>,
    representation: Representation,
}

impl Plan {
    /// Checks `args` and reads the kept repertoire: every refusal comes here,
    /// before the first process starts.
    fn of(args: &FleetArgs) -> Result<Self> {
        let paths = dynamics::OfflinePaths::in_dir(&args.offline);
        let kept = dynamics::Repertoire::load(&paths.kept)
            .with_context(|| format!("reading the kept repertoire {}", paths.kept.display()))?;
        let envs = args
            .envs
            .iter()
            .map(|n| environment(n))
            .collect::<Result<Vec<_>>>()?;
        anyhow::ensure!(!envs.is_empty(), "--envs: at least one environment");
        anyhow::ensure!(!args.seeds.is_empty(), "--seed: at least one");
        let seconds_ok = |s: f64| s.is_finite() && s >= 0.0;
        anyhow::ensure!(
            args.kill_archive_after.is_none_or(seconds_ok)
                && seconds_ok(args.archive_down)
                && seconds_ok(args.final_clustering_wait),
            "--kill-archive-after, --archive-down and --final-clustering-wait take a finite number of seconds, at least 0"
        );
        anyhow::ensure!(args.robots > 0, "--robots: at least one");
        anyhow::ensure!(
            args.kill_robot_process
                .iter()
                .all(|k| k.role != live::Role::Archive),
            "--kill-robot-process: sim, learner or planner (the fleet's archive: --kill-archive-after)"
        );
        // Only sharing reads the seed archive; --share off ignores it.
        if args.share != Share::Off
            && let Some(seed_db) = &args.archive
        {
            refuse_foreign_archive(seed_db, &kept)?;
        }
        Ok(Self {
            paths,
            gaits: kept.len(),
            envs,
            representation: representation_of(args.model)?,
        })
    }
}

/// Runs the fleet one way (`share` on or off) with `seed` under `dir`.
fn run_once(args: &FleetArgs, plan: &Plan, seed: u64, share: bool, dir: &Path) -> Result<WayRun> {
    let Plan {
        paths,
        gaits,
        envs,
        representation,
    } = plan;
    let representation = *representation;
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let tag = on_off(share);
    let model = args.model;
    let robots: Vec<u32> = (0..args.robots as u32).map(|i| FIRST_ROBOT + i).collect();
    // One namespace and archive for the fleet, or one each.
    let namespace_of = |robot: u32| {
        if share {
            format!("colearn-fleet-{}-on", std::process::id())
        } else {
            format!("colearn-fleet-{}-off-{robot}", std::process::id())
        }
    };
    let db_of = |robot: u32| {
        if share {
            dir.join("archive.db")
        } else {
            dir.join(format!("archive-{robot}.db"))
        }
    };
    // With a seed archive, its clustering is the system every learner
    // starts with; saved where the archive's worker looks, it is also the
    // one the archive republishes and continues from.
    let mut first_system = None;
    if share && let Some(seed_db) = &args.archive {
        let db = db_of(0);
        std::fs::copy(seed_db, &db)
            .with_context(|| format!("copying {} into the fleet", seed_db.display()))?;
        // A fresh clustering is version 1.
        let system = archive_proc::recluster::system_file(
            &archive_proc::recluster::default_systems_dir(&db),
            1,
        );
        let options = archive_proc::cluster::ClusterOptions {
            representation,
            gibbs: dpmm::GibbsConfig {
                seed,
                ..dpmm::GibbsConfig::default()
            },
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            export_likelihoods: None,
            from: None,
            cancel: None,
        };
        let text = archive_proc::cluster_report::cluster_archive(
            &db,
            &args.offline,
            &options,
            &system,
            &dir.join("seed-clustering"),
        )?;
        eprintln!(
            "fleet: the seed archive {}: {}",
            seed_db.display(),
            text.trim_end().lines().last().unwrap_or("")
        );
        first_system = Some(system);
    }
    let mut archives = Vec::new();
    for &robot in if share { &robots[..1] } else { &robots[..] } {
        archives.push(spawn_archive(
            args,
            representation,
            seed,
            &paths.kept,
            &db_of(robot),
            &namespace_of(robot),
            &dir.join(if share {
                "archive.log".to_string()
            } else {
                format!("archive-{robot}.log")
            }),
        )?);
    }
    eprintln!(
        "fleet (sharing {tag}): {} robots x {} episodes, {} archive(s); logs in {}",
        robots.len(),
        args.episodes,
        archives.len(),
        dir.display()
    );
    let mut watch = ArchiveWatch::new(args);
    let robots_started = std::time::Instant::now();
    let results: Vec<Result<RobotRun>> = std::thread::scope(|s| {
        let handles: Vec<_> = robots
            .iter()
            .enumerate()
            .map(|(i, &robot)| {
                let e = envs[i % envs.len()];
                let run = live::LiveRun {
                    repertoire: paths.kept.clone(),
                    gaits: *gaits,
                    // The same starts with sharing on and off.
                    environment: robot::cli::EnvironmentArgs::of(
                        &offline::environments::simulated(&e.nominal),
                        seed * 1000 + u64::from(robot),
                    ),
                    model,
                    mixture: Some(MixtureFiles {
                        offline: args.offline.clone(),
                        system: first_system.clone(),
                    }),
                    starts: args.episodes,
                    max_steps: args.max_steps,
                    robot,
                    out: dir.join(format!("robot-{robot}")),
                    archive: ArchiveChoice::Shared,
                    namespace: namespace_of(robot),
                    timeout: Duration::from_secs(120 + 60 * args.episodes as u64),
                    kills: if robot == FIRST_ROBOT {
                        args.kill_robot_process.clone()
                    } else {
                        Vec::new()
                    },
                    swaps: Vec::new(),
                    // Several robots share the cores: the OS places them.
                    placement: PlacementChoice::Free.resolve(),
                };
                s.spawn(move || -> Result<RobotRun> {
                    let (episodes, events) =
                        live::run(&run).with_context(|| format!("robot {robot} ({})", e.name))?;
                    // Message headers number a robot's episodes from 0.
                    let versions = (0..episodes.len() as u64)
                        .map(|k| events.system_versions.get(&k).copied())
                        .collect();
                    Ok(RobotRun {
                        dir: run.out.clone(),
                        robot,
                        seed,
                        environment: e.name,
                        episodes,
                        versions,
                        restarts: events.restarts,
                    })
                })
            })
            .collect();
        // The archive's watch while the robots run: a dead archive is
        // started again (after `--archive-down` if the fleet killed it);
        // meanwhile the robots go on with their last system and their
        // episodes wait in their spools.
        while !handles.iter().all(|h| h.is_finished()) {
            watch.tick(&mut archives);
            std::thread::sleep(Duration::from_millis(50));
        }
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a robot's thread panicked")))
            })
            .collect()
    });
    eprintln!(
        "fleet (sharing {tag}): the robots finished in {:.1} s",
        robots_started.elapsed().as_secs_f64()
    );
    // Every robot is done and its episodes stored: the archives' last
    // clusterings are what the fleet learned. Wait for them (bounded),
    // still restarting an archive that dies.
    let dbs: Vec<PathBuf> = if share {
        vec![db_of(robots[0])]
    } else {
        robots.iter().map(|&r| db_of(r)).collect()
    };
    let deadline = std::time::Instant::now() + Duration::from_secs_f64(args.final_clustering_wait);
    let ends = loop {
        watch.tick(&mut archives);
        let ends = dbs
            .iter()
            .map(|db| ArchiveEnd::read(db, args.recluster_every))
            .collect::<Result<Vec<_>>>()?;
        if ends.iter().all(|e| e.caught_up) || std::time::Instant::now() >= deadline {
            break ends;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    for archive in &mut archives {
        archive.stop();
    }
    Ok(WayRun {
        share,
        robots: results.into_iter().collect::<Result<_>>()?,
        archives: ends,
    })
}

/// The fleet's watch over its archive processes: the kill it was asked to
/// inject, and restarting a dead one once its down time is over.
struct ArchiveWatch {
    kill_at: Option<std::time::Instant>,
    down_for: Duration,
    down_until: Option<std::time::Instant>,
}

impl ArchiveWatch {
    fn new(args: &FleetArgs) -> Self {
        Self {
            kill_at: args
                .kill_archive_after
                .map(|s| std::time::Instant::now() + Duration::from_secs_f64(s)),
            down_for: Duration::from_secs_f64(args.archive_down),
            down_until: None,
        }
    }

    fn tick(&mut self, archives: &mut [Managed]) {
        let now = std::time::Instant::now();
        if self.kill_at.is_some_and(|t| now >= t) {
            self.kill_at = None;
            eprintln!(
                "fleet: killing the archive (SIGKILL), down for {} s",
                self.down_for.as_secs_f64()
            );
            for a in archives.iter_mut() {
                a.kill();
            }
            self.down_until = Some(now + self.down_for);
        }
        if self.down_until.is_some_and(|t| now < t) {
            return;
        }
        self.down_until = None;
        for a in archives.iter_mut() {
            match a.exited() {
                Ok(Some(status)) => {
                    eprintln!("fleet: the archive exited ({status}); restarting it");
                    if let Err(e) = a.restart() {
                        tracing::error!("the archive could not restart: {e:#}");
                    }
                }
                Ok(None) => {}
                Err(e) => tracing::warn!("watching the archive: {e:#}"),
            }
        }
    }
}

/// An archive at the end of a fleet run: where its clustering stood.
#[derive(Clone, Debug)]
pub struct ArchiveEnd {
    /// The archive.
    pub db: PathBuf,
    /// Its newest system and the interactions stored.
    pub state: archive_proc::recluster::ClusteringState,
    /// Whether no clustering was due any more (the worker's rule).
    pub caught_up: bool,
}

impl ArchiveEnd {
    fn read(db: &Path, every: u64) -> Result<Self> {
        let state = archive_proc::recluster::ClusteringState::read(
            db,
            &archive_proc::recluster::default_systems_dir(db),
        )?;
        Ok(Self {
            db: db.to_path_buf(),
            caught_up: !state.due(every),
            state,
        })
    }

    /// One line for the report.
    pub fn describe(&self) -> String {
        let name = self.db.display();
        match &self.state.latest {
            Some(s) => format!(
                "{name}: newest adaptation system v{} ({} episodes, {} clusters) clustered {} of {} stored interactions{}",
                s.version,
                s.assignment.len(),
                s.clusters.len(),
                archive_proc::recluster::clustered_by(s),
                self.state.stored,
                if self.caught_up {
                    ""
                } else {
                    "; a clustering was still due when the fleet stopped"
                }
            ),
            None => format!(
                "{name}: no adaptation system ({} interactions stored)",
                self.state.stored
            ),
        }
    }
}

/// One way of a fleet run (sharing on or off).
#[derive(Clone, Debug)]
pub struct WayRun {
    /// Whether the robots shared one archive.
    pub share: bool,
    /// The robots.
    pub robots: Vec<RobotRun>,
    /// Its archives at the end (one with sharing, one per robot without).
    pub archives: Vec<ArchiveEnd>,
}

/// What a fleet run gives back.
#[derive(Debug)]
pub struct FleetOutcome {
    /// Each way's robots and archives (sharing on, then off).
    pub runs: Vec<WayRun>,
    /// The report written to `OUT/fleet.md`.
    pub report: String,
}

/// Runs `colearn fleet`: writes its report (`fleet.md`), `fleet.csv` and
/// `fleet.png` into `args.out`.
pub fn run(args: &FleetArgs) -> Result<FleetOutcome> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let plan = Plan::of(args)?;
    let ways: &[bool] = match args.share {
        Share::On => &[true],
        Share::Off => &[false],
        Share::Both => &[true, false],
    };
    let mut runs: Vec<WayRun> = Vec::new();
    for &seed in &args.seeds {
        // One seed: OUT/share-on; several: OUT/seed-S/share-on.
        let base = if args.seeds.len() == 1 {
            args.out.clone()
        } else {
            args.out.join(format!("seed-{seed}"))
        };
        for &share in ways {
            let dir = base.join(format!("share-{}", on_off(share)));
            let started = std::time::Instant::now();
            let way = run_once(args, &plan, seed, share, &dir)?;
            eprintln!(
                "fleet (seed {seed}, sharing {}): done in {:.1} s",
                on_off(share),
                started.elapsed().as_secs_f64()
            );
            // The report is over robots and seeds: one entry per way.
            match runs.iter_mut().find(|w| w.share == share) {
                Some(w) => {
                    w.robots.extend(way.robots);
                    w.archives.extend(way.archives);
                }
                None => runs.push(way),
            }
        }
    }
    let mut text = report(&runs, args.max_steps);
    let gained = gain(&runs, args.max_steps);
    if !gained.is_empty() {
        let _ = write!(text, "\n{gained}");
    }
    for way in &runs {
        let way_name = on_off(way.share);
        for a in &way.archives {
            let _ = writeln!(text, "\nsharing {way_name}: {}", a.describe());
        }
        for r in &way.robots {
            for (role, at) in &r.restarts {
                let _ = writeln!(
                    text,
                    "\nsharing {way_name}, seed {}: robot {} ({}): the {role} was restarted after {at} robot states",
                    r.seed, r.robot, r.environment
                );
            }
        }
    }
    // The control loops' latencies, every robot's steps together: the
    // archive's clustering must not disturb them.
    for WayRun { share, robots, .. } in &runs {
        let measures = robots
            .iter()
            .map(|r| crate::latency::measure(&r.dir.join("timings")))
            .collect::<Result<Vec<_>>>()?;
        let _ = writeln!(
            text,
            "\nsharing {}, every robot's control loop:\n```\n{}```",
            on_off(*share),
            crate::latency::table(&crate::latency::merge(measures))
        );
    }
    std::fs::write(args.out.join("fleet.md"), &text)?;
    std::fs::write(args.out.join("fleet.csv"), csv(&runs))?;
    plot(&runs, args.max_steps, &args.out.join("fleet.png"))?;
    Ok(FleetOutcome { runs, report: text })
}
