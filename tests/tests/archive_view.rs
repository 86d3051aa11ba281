//! A serving archive's clustering keeps what it has read (issue 29): a
//! [`ClusterView`] reads only the episodes stored since its last refresh,
//! computes only their likelihood rows, persists them, and a restarted view
//! reuses every persisted row, as does one over the rows a one-off
//! clustering persisted; the systems it makes are the ones a fresh
//! clustering of the whole archive makes.

use archive_proc::cluster::{ClusterOptions, ClusterView, OfflineInputs, cluster};
use dynamics::Representation;
use tests::offline_fixtures::{tiny_offline, two_environments_stored};

#[test]
fn a_view_computes_only_new_rows_and_a_restarted_one_reuses_them_all() {
    let dir = tests::temp_dir("archive-view");
    let paths = tiny_offline(&dir);
    let db = dir.join("archive.db");
    let (mut archive, episodes) = two_environments_stored(&paths, &db);
    let inputs = OfflineInputs::load(&dir).unwrap();
    let repr = Representation::Displacement;
    let rows = dir.join("likelihoods-xy.rows");
    let options = ClusterOptions {
        gibbs: dpmm::GibbsConfig {
            sweeps: 5,
            ..Default::default()
        },
        ..ClusterOptions::fresh(repr, 0, 2)
    };

    // Half the episodes stored first, then the rest.
    let (first, later) = episodes.split_at(2);
    drop(archive);
    std::fs::remove_file(&db).unwrap();
    for suffix in ["-wal", "-shm"] {
        let _ = std::fs::remove_file(format!("{}{suffix}", db.display()));
    }
    archive = archive_proc::Archive::open(&db).unwrap();
    for e in first {
        archive.store(&e.episode).unwrap();
    }
    let mut view = ClusterView::new(&inputs, repr, Some(&rows)).unwrap();
    let read = view.refresh(&archive, &inputs, 2).unwrap();
    assert_eq!(
        (read.episodes, read.rows_computed, read.rows_reused),
        (2, 2, 0)
    );
    view.cluster(&inputs, &options).unwrap();
    for e in later {
        archive.store(&e.episode).unwrap();
    }
    let read = view.refresh(&archive, &inputs, 2).unwrap();
    assert_eq!(
        (read.episodes, read.rows_computed),
        (later.len(), later.len())
    );
    let again = view.refresh(&archive, &inputs, 2).unwrap();
    assert_eq!(again.episodes, 0, "nothing new: nothing read");
    let kept_view = view.cluster(&inputs, &options).unwrap().system;

    // A restarted archive: every row from the file, none computed.
    let mut restarted = ClusterView::new(&inputs, repr, Some(&rows)).unwrap();
    let read = restarted.refresh(&archive, &inputs, 2).unwrap();
    assert_eq!(
        (read.episodes, read.rows_computed, read.rows_reused),
        (episodes.len(), 0, episodes.len())
    );
    let from_rows = restarted.cluster(&inputs, &options).unwrap().system;
    // Both the same as clustering the whole archive afresh.
    let fresh = cluster(&archive, &inputs, &options).unwrap().system;
    assert_eq!(kept_view, fresh);
    assert_eq!(from_rows, fresh);

    // A seed archive clustered once with a rows file (`archive-proc cluster
    // --likelihood-rows`, the fleet's seed): the same system, and a view
    // over that file afterwards (the served archive's first update)
    // computes no row.
    let seed_rows = dir.join("seed-xy.rows");
    let with_rows = ClusterOptions {
        likelihood_rows: Some(seed_rows.clone()),
        ..options.clone()
    };
    assert_eq!(
        cluster(&archive, &inputs, &with_rows).unwrap().system,
        fresh
    );
    let mut served = ClusterView::new(&inputs, repr, Some(&seed_rows)).unwrap();
    let read = served.refresh(&archive, &inputs, 2).unwrap();
    assert_eq!((read.rows_computed, read.rows_reused), (0, episodes.len()));
    std::fs::remove_dir_all(&dir).unwrap();
}
