//! The real `archive-proc serve --offline DIR` clusters what it stores, off
//! the upload path, and publishes the adaptation system on its service; a
//! subscriber that joins later still gets the latest (history 1).

use std::process::{Child, Command};
use std::time::{Duration, Instant};

use dynamics::{AdaptationSystem, artifact};
use ipc_ports::Ports;
use ipc_types::ServiceNames;
use tests::offline_fixtures::{tiny_offline, two_environments_stored};

struct Server(Child);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn the_archive_publishes_an_adaptation_system_of_what_it_stored() {
    let dir = tests::temp_dir("recluster");
    let paths = tiny_offline(&dir);
    let db = dir.join("archive.db");
    let (_, episodes) = two_environments_stored(&paths, &db);
    let namespace = format!("colearn-test-recluster-{}", std::process::id());
    let _server = Server(
        Command::new(tests::binary("archive-proc"))
            .args(["serve", "--namespace", &namespace, "--sweeps", "10", "--db"])
            .arg(&db)
            .arg("--offline")
            .arg(&dir)
            .spawn()
            .unwrap(),
    );
    // Wait for the system to be saved, then join as a late subscriber.
    let saved = db
        .with_file_name("archive.db.systems")
        .join("system-v1.sys");
    let start = Instant::now();
    while !saved.exists() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no system after 60 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let ports = Ports::new(ServiceNames::new(&namespace, 1)).unwrap();
    let subscriber = ports.system_subscriber().unwrap();
    let start = Instant::now();
    let sample = loop {
        if let Some(s) = subscriber.receive().unwrap() {
            break s;
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "nothing published in 30 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let header = *sample.user_header();
    let system: AdaptationSystem = artifact::decode(sample.payload(), &saved).unwrap();
    assert_eq!(header.version, 1);
    assert_eq!(system.version, 1);
    assert_eq!(header.byte_len as usize, sample.payload().len());
    assert_eq!(system.assignment.len(), episodes.len());
    assert_eq!(header.clusters as usize, system.clusters.len());
    assert_eq!(system, artifact::load::<AdaptationSystem>(&saved).unwrap());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The next prediction table for (`episode`, `step`), waking the learner
/// and keeping the system publisher's late joiners connected meanwhile.
fn table_for(
    tables: &ipc_ports::TableSubscriber,
    publisher: &ipc_ports::SystemPublisher,
    wake: &dyn Fn(),
    episode: u64,
    step: u32,
) -> ipc_types::PredictionTableHeader {
    let start = Instant::now();
    loop {
        ipc_ports::connect_late_joiners(&[publisher]).unwrap();
        while let Some(sample) = tables.receive().unwrap() {
            let h = *sample.user_header();
            if (h.header.episode, h.header.step) == (episode, step) {
                return h;
            }
        }
        wake();
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no table for episode {episode} step {step} in 30 s"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The mixture weights of `episode`'s `step` (the table's header and the
/// weights), within 30 s.
fn weights_for(
    weights: &ipc_ports::WeightsSubscriber,
    episode: u64,
    step: u32,
) -> (ipc_types::MixtureWeightsHeader, Vec<f64>) {
    let start = Instant::now();
    loop {
        while let Some(sample) = weights.receive().unwrap() {
            let h = *sample.user_header();
            if (h.header.episode, h.header.step) == (episode, step) {
                return (h, sample.payload().to_vec());
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no weights for episode {episode} step {step} in 30 s"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn a_learner_takes_a_newer_adaptation_system_at_the_next_episode_only() {
    use ipc_types::{Interaction, MessageHeader, RobotState, Topic};
    let dir = tests::temp_dir("system-swap");
    let paths = tiny_offline(&dir);
    // A system of the tiny offline directory, in process: two
    // environments' episodes clustered.
    let (archive, _) = two_environments_stored(&paths, &dir.join("archive.db"));
    let v1 = tests::offline_fixtures::tiny_system(
        &dir,
        &archive,
        dynamics::Representation::Displacement,
    );
    assert_eq!(v1.version, 1);
    let v1_path = dir.join("v1.sys");
    artifact::save(&v1, &v1_path).unwrap();
    let v2 = AdaptationSystem {
        version: 2,
        ..v1.clone()
    };

    let namespace = format!("colearn-test-swap-{}", std::process::id());
    let ports = Ports::new(ServiceNames::new(&namespace, 1)).unwrap();
    let states = ports.publisher::<RobotState>(Topic::RobotState).unwrap();
    let interactions = ports.publisher::<Interaction>(Topic::Interaction).unwrap();
    let tables = ports.table_subscriber().unwrap();
    let weights = ports.weights_subscriber().unwrap();
    let systems = ports.system_publisher().unwrap();
    let waker = ports.waker(ipc_ports::Inbox::Learner).unwrap();
    let wake = || {
        waker.notify().unwrap();
    };
    let _learner = Server(
        Command::new(tests::binary("learner-proc"))
            .args([
                "--model",
                "dpmm-xy",
                "--namespace",
                &namespace,
                "--repertoire",
            ])
            .arg(&paths.kept)
            .arg("--offline")
            .arg(&dir)
            .arg("--system")
            .arg(&v1_path)
            .spawn()
            .unwrap(),
    );
    ports
        .wait_for_subscribers::<RobotState>(Topic::RobotState, 1, Duration::from_secs(30))
        .unwrap();
    let mut sequence = 0;
    let mut send_state = |episode: u64, step: u32| {
        let mut s = RobotState {
            header: MessageHeader::new(1, episode, step, sequence),
            ..RobotState::default()
        };
        sequence += 1;
        s.header.stamp_now();
        states.send_copy(s).unwrap();
        wake();
    };
    send_state(1, 0);
    let first = table_for(&tables, &systems, &wake, 1, 0);
    assert_eq!(first.system_version, 1);
    assert!(first.mixture_weight_count >= 2, "{first:?}");
    // The table's weights, beside it with its header: Eq. 48's prior
    // (n_j : alpha over the clusters and the new situation).
    let (w_header, w) = weights_for(&weights, 1, 0);
    let expected = ipc_types::Expected {
        robot_id: 1,
        episode: 1,
        min_step: 0,
        gait_count: first.gait_count,
    };
    assert_eq!(w_header.validate(&w, &expected), Ok(()));
    assert_eq!(w_header.header, first.header);
    assert_eq!(w_header.system_version, 1);
    assert_eq!(w.len(), first.mixture_weight_count as usize);
    let total: f64 = v1
        .clusters
        .iter()
        .map(|c| f64::from(c.episodes))
        .sum::<f64>()
        + v1.alpha;
    for (got, c) in w.iter().zip(&v1.clusters) {
        assert!((got - f64::from(c.episodes) / total).abs() < 1e-9, "{w:?}");
    }
    assert!((w[w.len() - 1] - v1.alpha / total).abs() < 1e-9, "{w:?}");

    // A newer system mid-episode: the episode keeps v1.
    let bytes = artifact::encode(&v2, std::path::Path::new("v2")).unwrap();
    archive_proc::serve::publish_system(&systems, &v2, &bytes, 1).unwrap();
    let settle = Instant::now();
    while settle.elapsed() < Duration::from_millis(500) {
        ipc_ports::connect_late_joiners(&[&systems]).unwrap();
        wake();
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut i = Interaction {
        header: MessageHeader::new(1, 1, 0, 0),
        dx: 0.3,
        dy: 0.1,
        gait: 0,
        ..Interaction::default()
    };
    i.header.stamp_now();
    interactions.send_copy(i).unwrap();
    wake();
    let mid = table_for(&tables, &systems, &wake, 1, 1);
    assert_eq!(mid.system_version, 1, "a system changed mid-episode");

    // The next episode takes v2.
    send_state(2, 0);
    let next = table_for(&tables, &systems, &wake, 2, 0);
    assert_eq!(next.system_version, 2);
    drop(_learner);
    std::fs::remove_dir_all(&dir).unwrap();
}
