//! `colearn bench uplink`: the robot <-> archive link over zenoh on
//! loopback, measured in one run, TCP against TLS:
//!
//! - one upload's round trip (an uplink's query, the archive's commit with
//!   `synchronous = FULL`, the reply) for episodes of 10, 100 and 1,000
//!   interactions, p50 and p99, beside the commit alone (the same store on
//!   a file of its own, no network);
//! - throughput with 1, 4 and 16 uplinks uploading at once (a session
//!   each, 100-interaction episodes);
//! - the time from the archive publishing a new system to every one of N
//!   real `uplink-proc`s having republished it on its robot's iceoryx2
//!   service (what the robot's learner reads), median and worst.
//!
//! The archive's network side is the real one ([`archive_proc::net`]), in
//! this process; the uploads use the uplink's own call
//! ([`uplink_proc::link::upload`]).

use std::fmt::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use archive_link::{FleetCerts, FleetKeys, FleetManifest, Security, SystemMessage};
use archive_proc::Archive;
use archive_proc::net::{NetArchive, NetConfig};
use dynamics::{ArcParams, Episode, EpisodeId, EpisodeInteraction, RepertoireId};
use hdrhistogram::Histogram;
use ipc_types::UploadOutcome;
use uplink_proc::outbox::Answer;

/// `colearn bench uplink`'s options.
#[derive(clap::Args, Debug)]
pub struct UplinkBenchArgs {
    /// Uploads per episode size and transport.
    #[arg(long, default_value_t = 300)]
    pub uploads: usize,
    /// Uplinks (processes) for the system-propagation figure.
    #[arg(long, default_value_t = 8)]
    pub learners: usize,
    /// A few samples only (seconds).
    #[arg(long)]
    pub quick: bool,
}

const FLEET: &str = "bench";
const SIZES: [usize; 3] = [10, 100, 1000];
const UPLINKS: [usize; 3] = [1, 4, 16];
/// The throughput's episode size.
const THROUGHPUT_LEN: usize = 100;
/// Systems published for the propagation figure.
const SYSTEMS: u64 = 10;
/// A system's size on the wire (a quick-preset system is tens of KiB).
const SYSTEM_BYTES: usize = 64 * 1024;

fn episode(robot: u32, sequence: u64, len: usize) -> Episode {
    Episode {
        id: EpisodeId::new(robot, 0, sequence),
        robot,
        repertoire: RepertoireId(0xbe7c),
        recorded_at_ms: 1_700_000_000_000 + sequence,
        interactions: (0..len)
            .map(|i| {
                let t = sequence as f64 * 0.01 + i as f64 * 0.1;
                EpisodeInteraction {
                    gait: (i % 700) as u32,
                    displacement: [t.sin(), t.cos() / 3.0],
                    yaw_change: (t * 1.3).sin(),
                    arc: ArcParams::new(0.1 + t.sin().abs() / 5.0, t.cos() * 0.2, 0.1),
                    collided: i % 7 == 0,
                }
            })
            .collect(),
    }
}

fn free_port() -> Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

fn histogram() -> Histogram<u64> {
    // Microseconds, 1 us to 100 s, 3 significant digits.
    Histogram::new_with_bounds(1, 100_000_000, 3).unwrap_or_else(|_| Histogram::new(3).unwrap())
}

fn ms(us: u64) -> f64 {
    us as f64 / 1000.0
}

/// One transport's archive and how to reach it.
struct Rig {
    name: &'static str,
    endpoint: String,
    certs: Option<FleetCerts>,
    net: NetArchive,
}

impl Rig {
    fn security(&self, robot: u32) -> Result<Security> {
        Ok(match &self.certs {
            Some(c) => Security::MutualTls(c.robot(robot)?),
            None => Security::Insecure,
        })
    }

    fn session(&self, robot: u32) -> Result<archive_link::Session> {
        let config = archive_link::uplink_config(&self.endpoint, &self.security(robot)?)?;
        Ok(archive_link::open(config)?)
    }

    /// Drains the archive's decisions (the channel would only grow).
    fn drain(&self) -> usize {
        self.net.events().count()
    }
}

fn upload_ok(session: &archive_link::Session, keys: &FleetKeys, e: &Episode) -> Result<Duration> {
    let bytes = postcard::to_allocvec(e)?;
    let key = keys.episode(e.robot, e.id);
    let t0 = Instant::now();
    match uplink_proc::link::upload(session, &key, &bytes) {
        Answer::Replied(UploadOutcome::Stored | UploadOutcome::AlreadyStored, _) => {
            Ok(t0.elapsed())
        }
        other => bail!("upload of {} answered {other:?}", e.id),
    }
}

/// Uploads until the archive answers (the session's first route).
fn first_upload(session: &archive_link::Session, keys: &FleetKeys, e: &Episode) -> Result<()> {
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        match upload_ok(session, keys, e) {
            Ok(_) => return Ok(()),
            Err(_) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => return Err(e.context("the archive never answered")),
        }
    }
}

/// Runs the benchmark; returns its report.
pub fn run(args: &UplinkBenchArgs) -> Result<String> {
    let uploads = if args.quick { 30 } else { args.uploads.max(10) };
    let dir = std::env::temp_dir().join(format!("colearn-bench-uplink-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir)?;
    let result = bench(args, uploads, &dir);
    let _ = std::fs::remove_dir_all(&dir);
    result
}

fn start(name: &'static str, dir: &Path, tls: bool, robots: &[u32]) -> Result<Rig> {
    let certs = if tls {
        Some(FleetCerts::create(
            &dir.join(format!("certs-{name}")),
            FleetManifest {
                fleet: FLEET.into(),
                robots: robots.to_vec(),
                archive_hosts: vec!["127.0.0.1".into()],
            },
        )?)
    } else {
        None
    };
    let protocol = if tls { "tls" } else { "tcp" };
    let endpoint = format!("{protocol}/127.0.0.1:{}", free_port()?);
    let security = match &certs {
        Some(c) => Security::MutualTls(c.archive()?),
        None => Security::Insecure,
    };
    let db = dir.join(format!("{name}.db"));
    drop(Archive::open(&db)?);
    let net = NetArchive::start(
        &db,
        &NetConfig {
            listen: vec![endpoint.clone()],
            security,
            keys: FleetKeys::new(FLEET)?,
            robots: robots.to_vec(),
            drop_replies_after_commit: 0,
        },
    )?;
    Ok(Rig {
        name,
        endpoint,
        certs,
        net,
    })
}

fn bench(args: &UplinkBenchArgs, uploads: usize, dir: &Path) -> Result<String> {
    let keys = FleetKeys::new(FLEET)?;
    let robots: Vec<u32> = (1..=UPLINKS[2] as u32 + args.learners as u32).collect();
    let mut out = String::new();
    writeln!(
        out,
        "bench uplink: zenoh on loopback, {uploads} uploads per size, archive commits fsynced (FULL)\n"
    )?;
    writeln!(
        out,
        "| transport | interactions | round trip p50 ms | p99 ms | commit alone p50 ms | p99 ms |"
    )?;
    writeln!(out, "|---|---:|---:|---:|---:|---:|")?;
    let mut throughput_rows = Vec::new();
    let mut sequence = 1_000_000u64;
    for (name, tls) in [("tcp", false), ("tls", true)] {
        let rig = start(name, dir, tls, &robots)?;
        let session = rig.session(1)?;
        first_upload(&session, &keys, &episode(1, 0, 10))?;
        for len in SIZES {
            let mut round_trips = histogram();
            for _ in 0..uploads {
                sequence += 1;
                let t = upload_ok(&session, &keys, &episode(1, sequence, len))?;
                round_trips.saturating_record(t.as_micros() as u64);
            }
            rig.drain();
            // The commit alone: the same episodes into a file of their own.
            let commit_db = dir.join(format!("commit-{name}-{len}.db"));
            let mut archive = Archive::open(&commit_db)?;
            let mut commits = histogram();
            for k in 0..uploads {
                let e = episode(2, k as u64, len);
                let t0 = Instant::now();
                archive.store(&e)?;
                commits.saturating_record(t0.elapsed().as_micros() as u64);
            }
            writeln!(
                out,
                "| {} | {len} | {:.2} | {:.2} | {:.2} | {:.2} |",
                rig.name,
                ms(round_trips.value_at_quantile(0.5)),
                ms(round_trips.value_at_quantile(0.99)),
                ms(commits.value_at_quantile(0.5)),
                ms(commits.value_at_quantile(0.99)),
            )?;
        }
        drop(session);
        for k in UPLINKS {
            let per_uplink = (uploads / 2).max(10);
            let sessions = (0..k)
                .map(|i| rig.session(1 + i as u32))
                .collect::<Result<Vec<_>>>()?;
            for (i, s) in sessions.iter().enumerate() {
                sequence += 1;
                first_upload(s, &keys, &episode(1 + i as u32, sequence, 10))?;
            }
            let base = sequence + 1;
            sequence += per_uplink as u64 + 1;
            let t0 = Instant::now();
            std::thread::scope(|scope| -> Result<()> {
                let handles: Vec<_> = sessions
                    .iter()
                    .enumerate()
                    .map(|(i, s)| {
                        let keys = &keys;
                        scope.spawn(move || -> Result<()> {
                            for j in 0..per_uplink {
                                let e = episode(1 + i as u32, base + j as u64, THROUGHPUT_LEN);
                                upload_ok(s, keys, &e)?;
                            }
                            Ok(())
                        })
                    })
                    .collect();
                for h in handles {
                    h.join()
                        .map_err(|_| anyhow::anyhow!("an uploader panicked"))??;
                }
                Ok(())
            })?;
            let elapsed = t0.elapsed().as_secs_f64();
            rig.drain();
            throughput_rows.push((name, k, (k * per_uplink) as f64 / elapsed));
        }
        if tls {
            let propagation = propagation(&rig, args.learners, &robots[UPLINKS[2]..], dir)?;
            writeln!(out)?;
            writeln!(
                out,
                "| uplinks | uploads/s (episodes of {THROUGHPUT_LEN}) |"
            )?;
            writeln!(out, "|---|---|")?;
            for (name, k, rate) in &throughput_rows {
                writeln!(out, "| {k} over {name} | {rate:.0} |")?;
            }
            writeln!(out)?;
            writeln!(out, "{propagation}")?;
        }
    }
    Ok(out)
}

/// The time from a publication to `n` uplinks' republication (TLS).
fn propagation(rig: &Rig, n: usize, robots: &[u32], dir: &Path) -> Result<String> {
    let bin = supervisor::live::binaries_dir()?.join("uplink-proc");
    let certs = rig
        .certs
        .as_ref()
        .context("propagation is measured over TLS")?;
    let namespace = |r: u32| format!("colearn-bench-uplink-{}-{r}", std::process::id());
    let mut children = Vec::new();
    let mut subscribers = Vec::new();
    for &robot in robots.iter().take(n) {
        let args = uplink_proc::UplinkArgs {
            archive: rig.endpoint.clone(),
            robot,
            namespace: namespace(robot),
            spool: dir.join(format!("spool-{robot}")),
            certs: Some(certs.dir().to_path_buf()),
            insecure: false,
            fleet: None,
        };
        let log = std::fs::File::create(dir.join(format!("uplink-{robot}.log")))?;
        children.push(ChildGuard(
            std::process::Command::new(&bin)
                .args(args.to_args())
                .stdout(std::process::Stdio::null())
                .stderr(log)
                .spawn()
                .with_context(|| format!("starting {}", bin.display()))?,
        ));
        let ports = ipc_ports::Ports::new(ipc_types::ServiceNames::new(&namespace(robot), robot))?;
        let subscriber = ports.system_subscriber()?;
        subscribers.push((ports, subscriber));
    }
    // Wait until every uplink holds the first system: they are connected.
    let payload: Vec<u8> = (0..SYSTEM_BYTES).map(|i| (i % 251) as u8).collect();
    let mut times = Vec::new();
    for version in 1..=SYSTEMS + 1 {
        let message = SystemMessage {
            version,
            clusters: 4,
            bytes: payload.clone(),
        };
        let t0 = Instant::now();
        rig.net.publish(&message)?;
        let deadline = t0 + Duration::from_secs(if version == 1 { 30 } else { 10 });
        let mut held = vec![false; subscribers.len()];
        while held.iter().any(|h| !h) {
            for (k, (_, s)) in subscribers.iter().enumerate() {
                while let Some(sample) = s.receive()? {
                    if sample.user_header().version == version {
                        held[k] = true;
                    }
                }
            }
            if Instant::now() > deadline {
                bail!(
                    "system {version}: {} of {} uplinks republished it in time",
                    held.iter().filter(|h| **h).count(),
                    held.len()
                );
            }
            std::thread::sleep(Duration::from_micros(200));
        }
        // The first is the connection's warm-up, not a figure.
        if version > 1 {
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    times.sort_by(f64::total_cmp);
    Ok(format!(
        "a new system ({} KiB) to all {n} uplinks' learner services over TLS: median {:.1} ms, worst {:.1} ms ({SYSTEMS} systems)",
        SYSTEM_BYTES / 1024,
        times[times.len() / 2],
        times[times.len() - 1]
    ))
}

struct ChildGuard(std::process::Child);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
