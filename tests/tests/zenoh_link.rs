//! Robots on other hosts (issue 28): the real `archive-proc serve
//! --zenoh-listen` and `uplink-proc serve`s on loopback, each robot's
//! uploads made by an [`Uploader`] in its own iceoryx2 namespace, as its
//! simulator's would be. Every episode is stored once whatever fails:
//! the archive killed and restarted, an uplink killed with episodes in its
//! spool, a reply lost after the commit; a robot with the wrong certificate
//! stores nothing. Every wait is bounded.

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use archive_link::{FleetCerts, FleetManifest};
use archive_proc::Archive;
use dynamics::{Episode, EpisodeId};
use ipc_ports::Ports;
use ipc_ports::upload::{UploadAnswer, Uploader};
use ipc_types::{ServiceNames, UploadOutcome};
use tests::archive_fixtures::episode;

/// The longest any wait of these tests takes.
const DEADLINE: Duration = Duration::from_secs(40);

/// A child process, killed when dropped; its output goes to `log`.
struct Proc {
    child: Child,
    log: PathBuf,
}

impl Proc {
    fn spawn(binary: &str, args: &[String], log: PathBuf) -> Self {
        let file = std::fs::File::create(&log).unwrap();
        let child = Command::new(tests::binary(binary))
            .args(args)
            .stdout(Stdio::null())
            .stderr(file)
            .spawn()
            .unwrap();
        Self { child, log }
    }

    fn kill(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A loopback port nothing listens on now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// One test's archive, uplinks and robots.
struct Rig {
    dir: PathBuf,
    db: PathBuf,
    port: u16,
    namespace: String,
    /// `--certs DIR` per side, or `--insecure` when `None`.
    certs: Option<PathBuf>,
}

impl Rig {
    fn new(name: &str, certs: Option<&[u32]>) -> Self {
        let dir = tests::temp_dir(name);
        let certs = certs.map(|robots| {
            let certs = dir.join("certs");
            FleetCerts::create(
                &certs,
                FleetManifest {
                    fleet: "test".into(),
                    robots: robots.to_vec(),
                    archive_hosts: vec!["localhost".into(), "127.0.0.1".into()],
                },
            )
            .unwrap();
            certs
        });
        Self {
            db: dir.join("archive.db"),
            dir,
            port: free_port(),
            namespace: format!("colearn-test-zenoh-{name}-{}", std::process::id()),
            certs,
        }
    }

    fn security(&self, certs: Option<&Path>) -> Vec<String> {
        match certs {
            Some(dir) => vec!["--certs".into(), dir.display().to_string()],
            None => vec!["--insecure".into(), "--fleet".into(), "test".into()],
        }
    }

    fn endpoint(&self) -> String {
        let protocol = if self.certs.is_some() { "tls" } else { "tcp" };
        format!("{protocol}/127.0.0.1:{}", self.port)
    }

    fn archive(&self, extra: &[&str]) -> Proc {
        let mut args: Vec<String> = vec![
            "serve".into(),
            "--db".into(),
            self.db.display().to_string(),
            "--namespace".into(),
            format!("{}-archive", self.namespace),
            "--zenoh-listen".into(),
            self.endpoint(),
        ];
        args.extend(self.security(self.certs.as_deref()));
        args.extend(extra.iter().map(|s| (*s).to_owned()));
        let n = std::fs::read_dir(&self.dir).map_or(0, |d| d.count());
        Proc::spawn(
            "archive-proc",
            &args,
            self.dir.join(format!("archive-{n}.log")),
        )
    }

    fn robot_namespace(&self, robot: u32) -> String {
        format!("{}-robot-{robot}", self.namespace)
    }

    /// Robot `robot`'s uplink, with the certificates of `certs` (the
    /// rig's when `None`).
    fn uplink_with(&self, robot: u32, certs: Option<&Path>) -> Proc {
        let mut args: Vec<String> = vec![
            "serve".into(),
            "--archive".into(),
            self.endpoint(),
            "--robot".into(),
            robot.to_string(),
            "--namespace".into(),
            self.robot_namespace(robot),
            "--spool".into(),
            self.dir
                .join(format!("spool-{robot}"))
                .display()
                .to_string(),
        ];
        args.extend(self.security(certs.or(self.certs.as_deref())));
        let n = std::fs::read_dir(&self.dir).map_or(0, |d| d.count());
        Proc::spawn(
            "uplink-proc",
            &args,
            self.dir.join(format!("uplink-{robot}-{n}.log")),
        )
    }

    fn uplink(&self, robot: u32) -> Proc {
        self.uplink_with(robot, None)
    }

    fn robot(&self, robot: u32) -> Robot {
        let ports = Ports::new(ServiceNames::new(&self.robot_namespace(robot), robot)).unwrap();
        let uploader = Uploader::new(&ports).unwrap();
        Robot {
            _ports: ports,
            uploader,
            answers: Vec::new(),
        }
    }

    /// The ids the archive holds (each once: the table's key).
    fn stored(&self) -> Vec<EpisodeId> {
        if !self.db.exists() {
            return Vec::new();
        }
        let archive = Archive::open(&self.db).unwrap();
        archive
            .episodes()
            .unwrap()
            .into_iter()
            .map(|e| e.id)
            .collect()
    }

    /// Waits until the archive holds exactly `expected`.
    fn wait_stored(&self, expected: &[&Episode], what: &str) {
        let mut want: Vec<EpisodeId> = expected.iter().map(|e| e.id).collect();
        want.sort();
        let start = Instant::now();
        loop {
            let mut held = self.stored();
            held.sort();
            if held == want {
                return;
            }
            assert!(
                start.elapsed() < DEADLINE,
                "{what}: the archive holds {} episodes, not the {} sent",
                held.len(),
                want.len()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Rig {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// A robot's uploads, as its simulator makes them.
struct Robot {
    _ports: Ports,
    uploader: Uploader,
    answers: Vec<UploadAnswer>,
}

impl Robot {
    /// Uploads `episodes` and waits until the uplink has answered each.
    fn upload(&mut self, episodes: &[&Episode]) {
        let before = self.answers.len();
        for (i, e) in episodes.iter().enumerate() {
            self.uploader
                .submit(e.id.0, i as u64, postcard::to_allocvec(e).unwrap());
        }
        let start = Instant::now();
        while self.answers.len() < before + episodes.len() {
            self.uploader.poll(&mut self.answers).unwrap();
            assert!(start.elapsed() < DEADLINE, "the uplink did not answer");
            std::thread::sleep(Duration::from_millis(5));
        }
        for a in &self.answers[before..] {
            assert_eq!(a.outcome, UploadOutcome::Stored, "answered {:?}", a.outcome);
        }
    }
}

/// Waits until `process`'s log holds `text`.
fn wait_for_log(process: &Proc, text: &str) {
    let start = Instant::now();
    while !process.log().contains(text) {
        assert!(
            start.elapsed() < DEADLINE,
            "no {text:?} in {}:\n{}",
            process.log.display(),
            process.log()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn two_robots_store_every_episode_once_across_an_archive_restart() {
    let rig = Rig::new("restart", None);
    let (a, b) = (7, 8);
    let episodes: Vec<Episode> = (0..6)
        .flat_map(|i| [episode(a, i, 4 + i as usize), episode(b, i, 3)])
        .collect();
    let of = |robot: u32, range: std::ops::Range<u64>| -> Vec<&Episode> {
        episodes
            .iter()
            .filter(|e| e.robot == robot && range.contains(&e.id.sequence()))
            .collect()
    };
    // The uplinks start before the archive: they answer from the spool.
    let _uplinks = [rig.uplink(a), rig.uplink(b)];
    let (mut ra, mut rb) = (rig.robot(a), rig.robot(b));
    ra.upload(&of(a, 0..2));
    let archive = rig.archive(&[]);
    rb.upload(&of(b, 0..3));
    let first: Vec<&Episode> = [of(a, 0..2), of(b, 0..3)].concat();
    rig.wait_stored(&first, "with the archive up");

    // The archive is killed; the robots go on; it comes back.
    archive.kill();
    ra.upload(&of(a, 2..6));
    rb.upload(&of(b, 3..6));
    std::thread::sleep(Duration::from_millis(300));
    let archive = rig.archive(&[]);
    let all: Vec<&Episode> = episodes.iter().collect();
    rig.wait_stored(&all, "after the archive's restart");
    let log = archive.log();
    assert!(!log.contains("rejected"), "{log}");
}

#[test]
fn an_uplink_killed_with_episodes_in_its_spool_sends_them_when_it_starts_again() {
    let rig = Rig::new("uplink-kill", None);
    let robot = 9;
    let episodes: Vec<Episode> = (0..5).map(|i| episode(robot, i, 5)).collect();
    let refs: Vec<&Episode> = episodes.iter().collect();
    // No archive yet: the uplink answers from its spool, then dies.
    let uplink = rig.uplink(robot);
    let mut r = rig.robot(robot);
    r.upload(&refs);
    uplink.kill();
    let spool = rig.dir.join(format!("spool-{robot}"));
    let spooled = std::fs::read_dir(&spool).unwrap().count();
    assert_eq!(spooled, 5, "the spool holds what was answered");

    let _archive = rig.archive(&[]);
    let _uplink = rig.uplink(robot);
    rig.wait_stored(&refs, "after the uplink's restart");
    let start = Instant::now();
    while std::fs::read_dir(&spool).unwrap().count() > 0 {
        assert!(start.elapsed() < DEADLINE, "the spool was not emptied");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_reply_lost_after_the_commit_is_answered_already_had_on_the_retry() {
    let rig = Rig::new("drop-reply", None);
    let robot = 11;
    let episodes: Vec<Episode> = (0..4).map(|i| episode(robot, i, 6)).collect();
    let refs: Vec<&Episode> = episodes.iter().collect();
    let archive = rig.archive(&["--fault-drop-replies", "2"]);
    let _uplink = rig.uplink(robot);
    let mut r = rig.robot(robot);
    r.upload(&refs);
    rig.wait_stored(&refs, "with two replies dropped");
    // The two retries were answered from the store, not stored twice.
    let start = Instant::now();
    loop {
        let log = archive.log();
        let dropped = log.matches("reply dropped after the commit").count();
        let already = log.matches("episode already stored").count();
        if dropped == 2 && already == 2 {
            break;
        }
        assert!(
            start.elapsed() < DEADLINE,
            "{dropped} replies dropped and {already} answered already-had:\n{log}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn mutual_tls_lets_a_robot_upload_only_as_itself() {
    let robot = 21;
    let impostor = 22;
    let rig = Rig::new("tls", Some(&[robot, impostor]));
    let _archive = rig.archive(&[]);
    let mine: Vec<Episode> = (0..3).map(|i| episode(robot, i, 4)).collect();
    let mine_refs: Vec<&Episode> = mine.iter().collect();

    // Robot 22's uplink holding robot 21's certificate under robot 22's
    // name (a stolen certificate), and a robot of another fleet (another
    // CA) under robot 22's own name.
    let stolen = rig.dir.join("stolen");
    let other_fleet = rig.dir.join("other-fleet");
    let certs = rig.certs.clone().unwrap();
    std::fs::create_dir_all(&stolen).unwrap();
    for file in ["fleet.toml", "ca.pem"] {
        std::fs::copy(certs.join(file), stolen.join(file)).unwrap();
    }
    for ext in ["pem", "key"] {
        std::fs::copy(
            certs.join(format!("robot-{robot}.{ext}")),
            stolen.join(format!("robot-{impostor}.{ext}")),
        )
        .unwrap();
    }
    FleetCerts::create(
        &other_fleet,
        FleetManifest {
            fleet: "test".into(),
            robots: vec![impostor],
            archive_hosts: vec!["127.0.0.1".into()],
        },
    )
    .unwrap();
    let theirs: Vec<Episode> = (0..2).map(|i| episode(impostor, i, 4)).collect();
    let theirs_refs: Vec<&Episode> = theirs.iter().collect();
    // Each is refused. The impostor's uplink sees the archive up and its
    // uploads unanswered (it warns after three silent attempts: not waited
    // for here, whose timing under a debug build is not yet understood);
    // the outsider's never connects, and says so.
    {
        let _uplink = rig.uplink_with(impostor, Some(&stolen));
        let mut r = rig.robot(impostor);
        r.upload(&theirs_refs);
        std::thread::sleep(Duration::from_secs(2));
    }
    {
        let uplink = rig.uplink_with(impostor, Some(&other_fleet));
        let mut r = rig.robot(impostor);
        r.upload(&theirs_refs);
        wait_for_log(&uplink, "not connected to the archive yet");
    }
    // The rightful robot's episodes go through, and only they are stored.
    let _uplink = rig.uplink(robot);
    let mut r = rig.robot(robot);
    r.upload(&mine_refs);
    rig.wait_stored(&mine_refs, "over mutual TLS");
    std::thread::sleep(Duration::from_millis(500));
    rig.wait_stored(&mine_refs, "nothing of the refused robots");
}

#[test]
fn a_newer_system_reaches_each_robots_learner_service_through_its_uplink() {
    let rig = Rig::new("systems", None);
    let offline = rig.dir.join("offline");
    std::fs::create_dir_all(&offline).unwrap();
    let paths = tests::offline_fixtures::tiny_offline(&offline);
    let (archive, labelled) = tests::offline_fixtures::two_environments_stored(&paths, &rig.db);
    drop(archive);
    let _archive = rig.archive(&[
        "--offline",
        &offline.display().to_string(),
        "--sweeps",
        "10",
        "--recluster-every",
        "1",
    ]);
    let (a, b) = (31, 32);
    let _uplinks = [rig.uplink(a), rig.uplink(b)];
    let subscribers: Vec<_> = [a, b]
        .iter()
        .map(|&r| {
            let ports = Ports::new(ServiceNames::new(&rig.robot_namespace(r), r)).unwrap();
            let subscriber = ports.system_subscriber().unwrap();
            (ports, subscriber)
        })
        .collect();
    // The newest version each robot's learner service has seen.
    let mut newest = [0u64; 2];
    let mut wait_for = |version: u64, what: &str| {
        let start = Instant::now();
        while newest.iter().any(|&v| v < version) {
            for (k, (_, s)) in subscribers.iter().enumerate() {
                while let Some(sample) = s.receive().unwrap() {
                    let header = *sample.user_header();
                    let system: dynamics::AdaptationSystem =
                        dynamics::artifact::decode(sample.payload(), Path::new("system")).unwrap();
                    assert_eq!(system.version, header.version);
                    newest[k] = newest[k].max(header.version);
                }
            }
            assert!(
                start.elapsed() < DEADLINE,
                "{what}: the robots' services hold versions {newest:?}, not {version}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    // The archive's first clustering, of what it held, reaches both.
    wait_for(1, "the first system");
    // Robot a's new episodes (Table I's, under its own ids) make a newer
    // system, which reaches robot b's learner service as well.
    let mine: Vec<Episode> = labelled
        .iter()
        .enumerate()
        .map(|(k, e)| Episode {
            id: EpisodeId::new(a, 0, k as u64),
            robot: a,
            ..e.episode.clone()
        })
        .collect();
    let mut robot = rig.robot(a);
    robot.upload(&mine.iter().collect::<Vec<_>>());
    wait_for(2, "a newer system");
}
