//! Running a fleet: the archives, one live pipeline per robot, the fault
//! injection, the final clustering wait and the report's files.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result};
use dynamics::Representation;
use dynamics::Scenario;
use dynamics::table1::ScenarioEnvironment;
use learner_proc::Model;
use supervisor::live::{self, ArchiveChoice, Managed, MixtureFiles, PlacementChoice};

use crate::hosts::{Hosts, LinkFaults};
use crate::net::{NetPlan, spooled};
use crate::watch::ArchiveWatch;

use crate::args::{FIRST_ROBOT, FleetArgs, HostsChoice, Share, Transport};
use crate::report::{csv, gain, gain_table, on_off, plot, report};
use crate::runs::{ArchiveEnd, FleetOutcome, RobotRun, WayRun};

/// The environments `names` of `scenario` (all of them if none is named).
fn environments(scenario: &Scenario, names: &[String]) -> Result<Vec<ScenarioEnvironment>> {
    if names.is_empty() {
        return Ok(scenario.environments.clone());
    }
    names
        .iter()
        .map(|name| {
            scenario.environment(name).cloned().with_context(|| {
                format!(
                    "--envs: {name:?} is not one of {}: {}",
                    if scenario.name == "table1" {
                        "Table I's".to_owned()
                    } else {
                        format!("scenario {}'s", scenario.name)
                    },
                    scenario.names()
                )
            })
        })
        .collect()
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

/// The archive process of `namespace` on `db`, re-clustering, and
/// listening on the network if the fleet runs over zenoh.
#[allow(clippy::too_many_arguments)]
fn spawn_archive(
    args: &FleetArgs,
    representation: Representation,
    seed: u64,
    kept: &Path,
    db: &Path,
    namespace: &str,
    log: &Path,
    net: Option<&NetPlan>,
) -> Result<Managed> {
    let bin = live::binaries_dir()?;
    let archive = archive_proc::cli::ServeArgs {
        offline: Some(args.offline.clone()),
        representation: representation.into(),
        recluster_every: args.recluster_every,
        seed,
        clustering_nice: args.clustering_nice,
        split_merge: args.split_merge,
        zenoh_listen: net.map(NetPlan::listen).unwrap_or_default(),
        certs: net.and_then(|n| n.certs.clone()),
        insecure: net.is_some_and(|n| n.certs.is_none()),
        ..live::archive_serve_args(db, kept, namespace)
    };
    Managed::spawn(
        "archive",
        &bin.join("archive-proc"),
        &archive.to_args(),
        log,
        &[],
    )
}

/// What every seed and way of a fleet run shares, checked once before any
/// robot starts.
struct Plan {
    paths: dynamics::OfflinePaths,
    gaits: usize,
    envs: Vec<ScenarioEnvironment>,
    representation: Representation,
}

impl Plan {
    /// Checks `args` and reads the kept repertoire: every refusal comes here,
    /// before the first process starts.
    fn of(args: &FleetArgs) -> Result<Self> {
        let paths = dynamics::OfflinePaths::in_dir(&args.offline);
        let kept = dynamics::Repertoire::load(&paths.kept)
            .with_context(|| format!("reading the kept repertoire {}", paths.kept.display()))?;
        let scenario = Scenario::load_or_table1(args.scenario.as_deref())?;
        let envs = environments(&scenario, &args.envs)?;
        anyhow::ensure!(!envs.is_empty(), "--envs: at least one environment");
        anyhow::ensure!(!args.seeds.is_empty(), "--seed: at least one");
        // Bounded (11.6 days): a time as a Duration past an Instant.
        let seconds_ok = |s: f64| (0.0..=1e6).contains(&s);
        anyhow::ensure!(
            args.kill_archive_after.iter().all(|&s| seconds_ok(s))
                && seconds_ok(args.archive_down)
                && seconds_ok(args.final_clustering_wait),
            "--kill-archive-after, --archive-down and --final-clustering-wait take a number of seconds from 0 to 1e6"
        );
        anyhow::ensure!(args.robots > 0, "--robots: at least one");
        anyhow::ensure!(
            args.hosts == HostsChoice::Loopback || args.transport == Transport::Zenoh,
            "--hosts netns: only with --transport zenoh (robots on shared memory share one host)"
        );
        anyhow::ensure!(
            args.link_faults.is_empty() || args.hosts == HostsChoice::Netns,
            "--link-faults: only with --hosts netns (robots on loopback have no link to cut; \
             --kill-archive-after cuts them all off)"
        );
        anyhow::ensure!(
            args.link_faults.iter().all(|&s| seconds_ok(s)) && seconds_ok(args.link_down),
            "--link-faults and --link-down take a number of seconds from 0 to 1e6"
        );
        if args.hosts == HostsChoice::Netns && args.share != Share::Off {
            crate::hosts::check()?;
        }
        anyhow::ensure!(
            !args.insecure || args.transport == Transport::Zenoh,
            "--insecure: only with --transport zenoh (shared memory has no network to secure)"
        );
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

/// Copies the seed archive `seed_db` to `db`, where the fleet's archive
/// will serve it, and checks that it holds episodes the clustering can use
/// (of the kept repertoire `kept`); returns their labels (read before the
/// archive opens it), for the seed clustering's agreement.
fn copy_seed_archive(
    seed_db: &Path,
    db: &Path,
    kept: &Path,
) -> Result<HashMap<dynamics::EpisodeId, String>> {
    std::fs::copy(seed_db, db)
        .with_context(|| format!("copying {} into the fleet", seed_db.display()))?;
    let archive = archive_proc::Archive::open_existing(db)
        .with_context(|| format!("opening the seed archive {}", seed_db.display()))?;
    let kept = dynamics::Repertoire::load(kept)?;
    let (usable, skipped) = archive_proc::cluster::usable(
        archive.episodes()?,
        dynamics::RepertoireId::of(&kept),
        kept.len(),
    );
    anyhow::ensure!(
        !usable.is_empty(),
        "the seed archive {} holds no episode the clustering can use ({} skipped{})",
        seed_db.display(),
        skipped.len(),
        skipped.first().map_or(String::new(), |s| format!(
            ", the first because {}",
            s.reason
        ))
    );
    archive_proc::cluster_report::label_names(&archive)
}

/// Waits for the fleet's archive to publish its clustering of the seed
/// archive (version 1, saved in its systems directory), the system every
/// learner starts with. The archive's own worker clusters it, as any
/// archive does what it holds at start, so that worker starts the robots'
/// updates with the seed's episodes read, their likelihood rows and the
/// large clusters' statistics in hand (issue 29: read again from the
/// database under the robots' load, 10,000 episodes took the first update
/// 23 s). Fails if the archive exits meanwhile.
fn await_seed_system(
    archive: &mut Managed,
    seed_db: &Path,
    db: &Path,
    labels: &HashMap<dynamics::EpisodeId, String>,
) -> Result<PathBuf> {
    let system =
        archive_proc::recluster::system_file(&archive_proc::recluster::default_systems_dir(db), 1);
    let started = std::time::Instant::now();
    let (mut said, mut checked) = (0u64, 0u64);
    loop {
        if let Ok(s) = dynamics::artifact::load::<dynamics::AdaptationSystem>(&system) {
            let agreement = archive_proc::cluster_report::system_agreement(&s, labels);
            let (m, ari) = agreement.map_or(("-".to_string(), "-".to_string()), |a| {
                (a.misclassified.to_string(), format!("{:.3}", a.ari))
            });
            progress::line(&format!(
                "fleet: the seed archive {}: clustered by the archive in {:.1} s: {} {} episodes, {} clusters, misclassified {m}, ARI {ari}",
                seed_db.display(),
                started.elapsed().as_secs_f64(),
                s.representation.short_name(),
                s.assignment.len(),
                s.clusters.len()
            ));
            return Ok(system);
        }
        if let Some(status) = archive.exited()? {
            anyhow::bail!(
                "the archive exited ({status}) while clustering the seed archive {}; its log: {}",
                seed_db.display(),
                archive.log().display()
            );
        }
        let seconds = started.elapsed().as_secs();
        // A failed clustering waits for more data, which no robot brings
        // yet: its log is read once a second.
        if seconds > checked
            && std::fs::read_to_string(archive.log())
                .is_ok_and(|l| l.contains(archive_proc::recluster::CLUSTERING_FAILED))
        {
            anyhow::bail!(
                "the archive could not cluster the seed archive {}; its log: {}",
                seed_db.display(),
                archive.log().display()
            );
        }
        checked = seconds;
        if seconds >= said + 15 {
            said = seconds;
            progress::line(&format!(
                "fleet: the archive is clustering the seed archive ({seconds} s)"
            ));
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Where one way of the fleet lives: one namespace and archive for the
/// fleet when it shares, one each when not.
struct WayFiles<'a> {
    dir: &'a Path,
    share: bool,
    /// Over zenoh: each robot its own namespace and uplink.
    net: Option<NetPlan>,
}

impl WayFiles<'_> {
    /// The archive's namespace (its local service; over zenoh, no robot's).
    fn archive_namespace(&self, robot: u32) -> String {
        if self.share && self.net.is_some() {
            format!("colearn-fleet-{}-on-archive", std::process::id())
        } else {
            self.namespace(robot)
        }
    }

    fn namespace(&self, robot: u32) -> String {
        if self.share && self.net.is_some() {
            format!("colearn-fleet-{}-on-robot-{robot}", std::process::id())
        } else if self.share {
            format!("colearn-fleet-{}-on", std::process::id())
        } else {
            format!("colearn-fleet-{}-off-{robot}", std::process::id())
        }
    }

    fn db(&self, robot: u32) -> PathBuf {
        if self.share {
            self.dir.join("archive.db")
        } else {
            self.dir.join(format!("archive-{robot}.db"))
        }
    }

    fn archive_log(&self, robot: u32) -> PathBuf {
        if self.share {
            self.dir.join("archive.log")
        } else {
            self.dir.join(format!("archive-{robot}.log"))
        }
    }

    /// The robots whose archives run: the first for all, or each its own.
    fn archive_owners<'r>(&self, robots: &'r [u32]) -> &'r [u32] {
        if self.share { &robots[..1] } else { robots }
    }
}

/// Robot `robot`'s live run in environment `e`, starting with `system`.
fn robot_run(
    args: &FleetArgs,
    plan: &Plan,
    files: &WayFiles<'_>,
    seed: u64,
    robot: u32,
    e: &ScenarioEnvironment,
    system: Option<PathBuf>,
) -> live::LiveRun {
    live::LiveRun {
        repertoire: plan.paths.kept.clone(),
        gaits: plan.gaits,
        // The same starts with sharing on and off.
        environment: sim_proc::cli::EnvironmentArgs::of(
            &robot::Environment::of_label(&e.nominal),
            seed * 1000 + u64::from(robot),
        ),
        model: args.model,
        mixture: Some(MixtureFiles {
            offline: args.offline.clone(),
            system,
        }),
        starts: args.episodes,
        max_steps: args.max_steps,
        robot,
        out: files.dir.join(format!("robot-{robot}")),
        archive: ArchiveChoice::Shared,
        namespace: files.namespace(robot),
        timeout: Duration::from_secs(120 + 60 * args.episodes as u64),
        kills: if robot == FIRST_ROBOT {
            args.kill_robot_process.clone()
        } else {
            Vec::new()
        },
        swaps: Vec::new(),
        // Several robots share the cores: the OS places them.
        placement: PlacementChoice::Free.resolve(),
        planner: live::PlannerKind::Colearn,
        network: files.net.as_ref().and_then(|n| n.network_of(robot)),
    }
}

/// Runs one robot's pipeline to its end (on its own thread, under its own
/// log span).
fn run_robot(run: &live::LiveRun, seed: u64, e: &ScenarioEnvironment) -> Result<RobotRun> {
    let robot = run.robot;
    let _span = ipc_ports::log::process_span("supervisor", robot).entered();
    let (episodes, events) =
        live::run(run).with_context(|| format!("robot {robot} ({})", e.name))?;
    // Message headers number a robot's episodes from 0.
    let versions = (0..episodes.len() as u64)
        .map(|k| events.system_versions.get(&k).copied())
        .collect();
    Ok(RobotRun {
        dir: run.out.clone(),
        robot,
        seed,
        environment: e.name.to_string(),
        damaged: e.nominal.damaged_leg.is_some(),
        episodes,
        versions,
        restarts: events.restarts,
    })
}

/// Runs the fleet one way (`share` on or off) with `seed` under `dir`.
fn run_once(args: &FleetArgs, plan: &Plan, seed: u64, share: bool, dir: &Path) -> Result<WayRun> {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let robots: Vec<u32> = (0..args.robots as u32).map(|i| FIRST_ROBOT + i).collect();
    let net = match (share, args.transport) {
        (true, Transport::Zenoh) => {
            let hosts = match args.hosts {
                HostsChoice::Netns => Some(Hosts::create(&robots)?),
                HostsChoice::Loopback => None,
            };
            Some(NetPlan::new(dir, &robots, args.insecure, hosts)?)
        }
        _ => None,
    };
    let files = WayFiles { dir, share, net };
    let tag = on_off(share);
    // With a seed archive, the archive's clustering of it is the system
    // every learner starts with.
    let seed_archive = match (&args.archive, share) {
        (Some(seed_db), true) => Some((
            seed_db,
            copy_seed_archive(seed_db, &files.db(0), &plan.paths.kept)?,
        )),
        _ => None,
    };
    let mut archives = Vec::new();
    for &robot in files.archive_owners(&robots) {
        archives.push(spawn_archive(
            args,
            plan.representation,
            seed,
            &plan.paths.kept,
            &files.db(robot),
            &files.archive_namespace(robot),
            &files.archive_log(robot),
            files.net.as_ref(),
        )?);
    }
    let first_system = match &seed_archive {
        Some((seed_db, labels)) => Some(await_seed_system(
            &mut archives[0],
            seed_db,
            &files.db(0),
            labels,
        )?),
        None => None,
    };
    let mut uplinks = Vec::new();
    if let Some(net) = &files.net {
        for &robot in &robots {
            uplinks.push(net.uplink(robot, &files.namespace(robot), dir)?);
        }
    }
    let mut uplink_watch = ArchiveWatch::new(&[], 0.0, uplinks.len());
    progress::line(&format!(
        "fleet (sharing {tag}): {} robots x {} episodes, {} archive(s); logs in {}",
        robots.len(),
        args.episodes,
        archives.len(),
        dir.display()
    ));
    let mut watch = ArchiveWatch::new(&args.kill_archive_after, args.archive_down, archives.len());
    let hosts = files.net.as_ref().and_then(|n| n.hosts.as_ref());
    let mut link_faults = LinkFaults::new(
        if hosts.is_some() {
            &args.link_faults
        } else {
            &[]
        },
        args.link_down,
        robots.len(),
    );
    let robots_started = std::time::Instant::now();
    let results: Vec<Result<RobotRun>> = std::thread::scope(|s| {
        let handles: Vec<_> = robots
            .iter()
            .enumerate()
            .map(|(i, &robot)| {
                let e = &plan.envs[i % plan.envs.len()];
                let run = robot_run(args, plan, &files, seed, robot, e, first_system.clone());
                s.spawn(move || run_robot(&run, seed, e))
            })
            .collect();
        // The archive's watch while the robots run: a dead archive is
        // started again (after `--archive-down` if the fleet killed it);
        // meanwhile the robots go on with their last system and their
        // episodes wait in their spools.
        while !handles.iter().all(|h| h.is_finished()) {
            watch.tick(&mut archives);
            uplink_watch.tick(&mut uplinks);
            if let Some(hosts) = hosts {
                link_faults.tick(hosts);
            }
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
    progress::line(&format!(
        "fleet (sharing {tag}): the robots finished in {:.1} s",
        robots_started.elapsed().as_secs_f64()
    ));
    // No new link faults; those under way run their time while the spools
    // drain.
    link_faults.no_more();
    if link_faults.made() > 0 {
        progress::line(&format!(
            "fleet (sharing {tag}): {} link faults injected",
            link_faults.made()
        ));
    }
    // Every robot is done and its episodes stored: the archives' last
    // clusterings are what the fleet learned. Wait for them (bounded),
    // still restarting an archive that dies.
    let dbs: Vec<PathBuf> = files
        .archive_owners(&robots)
        .iter()
        .map(|&r| files.db(r))
        .collect();
    let wait = Duration::from_secs_f64(args.final_clustering_wait);
    if files.net.is_some() {
        // Over zenoh, the robots' last episodes may still be on their way
        // (in the uplinks' spools): the clustering waits for them.
        let drained = drain_uplinks(dir, &robots, wait, || {
            watch.tick(&mut archives);
            uplink_watch.tick(&mut uplinks);
            if let Some(hosts) = hosts {
                link_faults.tick(hosts);
            }
        });
        if let Some(hosts) = hosts {
            link_faults.end(hosts);
        }
        progress::line(&format!(
            "fleet (sharing {tag}): the uplinks' spools {}",
            match drained {
                Some(t) => format!("drained {:.1} s after the robots finished", t.as_secs_f64()),
                None => format!("still hold {} episodes", spooled(dir, &robots)),
            }
        ));
    }
    let ends = wait_for_clustering(&mut watch, &mut archives, &dbs, args.recluster_every, wait)?;
    for process in uplinks.iter_mut().chain(&mut archives) {
        process.stop();
    }
    // The archives' domains (over zenoh, no robot's) are swept by no robot.
    for &robot in files.archive_owners(&robots) {
        let namespace = files.archive_namespace(robot);
        if let Err(e) = ipc_ports::clean_up_domain(&namespace) {
            tracing::warn!("cannot clean up the dead nodes of {namespace}: {e}");
        }
    }
    watch.check()?;
    uplink_watch.check()?;
    if let Some(failed) = link_faults.failed {
        anyhow::bail!("a link fault could not be made or undone: {failed}");
    }
    Ok(WayRun {
        share,
        robots: results.into_iter().collect::<Result<_>>()?,
        archives: ends,
    })
}

/// Waits, up to `wait`, for the uplinks' spools to empty, calling `tick`
/// (restarting an archive or uplink that dies, bringing back cut links)
/// as it waits; returns how long it took, or `None` if they still hold
/// episodes.
fn drain_uplinks(
    dir: &Path,
    robots: &[u32],
    wait: Duration,
    mut tick: impl FnMut(),
) -> Option<Duration> {
    let start = std::time::Instant::now();
    loop {
        tick();
        if spooled(dir, robots) == 0 {
            return Some(start.elapsed());
        }
        if start.elapsed() >= wait {
            return None;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Waits, up to `wait`, for the archives' clusterings to cover what is
/// stored (their rule with threshold `every`: no clustering due), still
/// restarting an archive that dies; returns where each stood.
fn wait_for_clustering(
    watch: &mut ArchiveWatch,
    archives: &mut [Managed],
    dbs: &[PathBuf],
    every: u64,
    wait: Duration,
) -> Result<Vec<ArchiveEnd>> {
    let deadline = std::time::Instant::now() + wait;
    loop {
        watch.tick(archives);
        let ends = dbs
            .iter()
            .map(|db| ArchiveEnd::read(db, every))
            .collect::<Result<Vec<_>>>()?;
        if ends.iter().all(|e| e.caught_up)
            || std::time::Instant::now() >= deadline
            || watch.given_up.is_some()
        {
            return Ok(ends);
        }
        std::thread::sleep(Duration::from_millis(100));
    }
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
            progress::line(&format!(
                "fleet (seed {seed}, sharing {}): done in {:.1} s",
                on_off(share),
                started.elapsed().as_secs_f64()
            ));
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
    let gained = gain_table(&gain(&runs, args.max_steps));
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
            .map(|r| supervisor::latency::measure(&r.dir.join("timings")))
            .collect::<Result<Vec<_>>>()?;
        let _ = writeln!(
            text,
            "\nsharing {}, every robot's control loop:\n```\n{}```",
            on_off(*share),
            supervisor::latency::table(&supervisor::latency::merge(measures))
        );
    }
    std::fs::write(args.out.join("fleet.md"), &text)?;
    std::fs::write(args.out.join("fleet.csv"), csv(&runs))?;
    plot(&runs, args.max_steps, &args.out.join("fleet.png"))?;
    Ok(FleetOutcome { runs, report: text })
}
