//! The real `archive-proc serve --offline DIR` clusters what it stores, off
//! the upload path, and publishes the adaptation system on its service; a
//! subscriber that joins later still gets the latest (history 1).

use std::process::{Child, Command};
use std::time::{Duration, Instant};

use archive_proc::Archive;
use dynamics::{AdaptationSystem, OfflinePaths, artifact};
use ipc_ports::Ports;
use ipc_types::ServiceNames;
use offline::basis::BasisSettings;
use offline::{OfflineSettings, Preset, chain};

/// A tiny offline directory over the tiny repertoire: a handful of
/// environments and prior samples, enough to cluster with.
fn tiny_offline(dir: &std::path::Path) -> OfflinePaths {
    let p = OfflinePaths::in_dir(dir);
    tests::tiny_repertoire().save(&p.repertoire).unwrap();
    let mut s = OfflineSettings::preset(Preset::Quick, 3, 2);
    s.basis_environments_per_damage = 1;
    s.basis = BasisSettings {
        max_size: 4,
        refine_iterations: 20,
        threads: 2,
        ..BasisSettings::default()
    };
    s.prior_environments = 6;
    s.prior_interactions = 16;
    let measured = dynamics::Repertoire::load(&p.repertoire).unwrap();
    let data = chain::distortions_stage(&measured, &p.distortions, &s).unwrap();
    let (basis, kept) = chain::basis_stage(&measured, &data, &p.basis, &p.kept, &s).unwrap();
    chain::priors_stage(&kept, &basis, &p.priors, &s).unwrap();
    p
}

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
    let kept = dynamics::Repertoire::load(&paths.kept).unwrap();
    // Two environments' episodes, stored as the robots' uploads would be.
    let envs = [offline::table1::TABLE_I[0], offline::table1::TABLE_I[2]].map(|mut e| {
        e.episodes = 2;
        e
    });
    let episodes = offline::table1::generate(&kept, &envs, 4, 2, &|_| {}).unwrap();
    let db = dir.join("archive.db");
    {
        let mut archive = Archive::open(&db).unwrap();
        for e in &episodes {
            archive.store(&e.episode).unwrap();
        }
    }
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
