//! `archive-proc synth-archive` (issue 29): a synthetic archive stores the
//! episodes `bench-cluster --offline` draws, as the clustering reads them
//! back, labelled with their generating environments.

use archive_proc::cluster::{OfflineInputs, episode_data};
use archive_proc::synthetic::{Generator, SYNTHETIC_ROBOT_BASE, write_archive};
use dynamics::Representation;
use tests::offline_fixtures::tiny_offline;

#[test]
fn a_written_archive_holds_the_generators_episodes_with_their_labels() {
    let dir = tests::temp_dir("archive-synth");
    tiny_offline(&dir);
    let inputs = OfflineInputs::load(&dir).unwrap();
    let generator = Generator::offline(&inputs, 3).unwrap();
    let db = dir.join("synthetic.db");
    let progress = std::cell::Cell::new(0);
    let written =
        write_archive(&generator, &inputs, 12, 7, &db, &|done| progress.set(done)).unwrap();
    assert_eq!(written.episodes, 12);
    assert_eq!(written.environments, 3);
    assert_eq!(progress.get(), 12);

    let archive = archive_proc::Archive::open_existing(&db).unwrap();
    let stored = archive.episodes().unwrap();
    assert_eq!(stored.len(), 12);
    assert_eq!(
        written.interactions,
        stored.iter().map(|e| e.interactions.len()).sum::<usize>()
    );
    // What the clustering reads of them is what the generator drew.
    let (drawn, truth) = generator.draw(12, 7).unwrap();
    let read = episode_data(&stored, &inputs, Representation::Displacement).unwrap();
    for (k, (a, b)) in read.iter().zip(&drawn).enumerate() {
        assert_eq!(a.interactions, b.interactions, "episode {k}");
        for (x, y) in a.datasets.iter().zip(&b.datasets) {
            for (u, v) in x.targets().iter().zip(y.targets()) {
                assert!((u - v).abs() < 1e-12, "episode {k}: {u} against {v}");
            }
        }
    }
    // Each labelled with its environment, under the robot of it.
    let labels = archive.labels().unwrap();
    for (e, &env) in stored.iter().zip(&truth) {
        assert_eq!(e.robot, SYNTHETIC_ROBOT_BASE + env as u32);
        let (name, label) = &labels[&e.id];
        assert!(name.starts_with(&format!("synthetic {env} (")), "{name}");
        assert_eq!(Some(label), generator.label(env));
    }
    // A second write to the same file is refused; so is a generator that
    // is not the simulator's.
    let again = write_archive(&generator, &inputs, 1, 7, &db, &|_| {}).unwrap_err();
    assert!(again.to_string().contains("exists"), "{again}");
    let random = Generator::synthetic(2, 1).unwrap();
    let refused =
        write_archive(&random, &inputs, 1, 7, &dir.join("other.db"), &|_| {}).unwrap_err();
    assert!(refused.to_string().contains("--offline"), "{refused}");
}
