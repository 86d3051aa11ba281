//! The store's contract: round trip, idempotence, conflicts, repertoires,
//! durability across reopen, order, export, and damaged files.

use archive_proc::{Archive, ArchiveError, ArchiveOptions, CSV_HEADER, Durability, StoreOutcome};
use dynamics::{EpisodeError, EpisodeId, RepertoireId};
use tests::archive_fixtures::{REPERTOIRE, TempDb, episode};

#[test]
fn a_stored_episode_reads_back_equal() {
    let db = TempDb::new("roundtrip");
    let mut archive = Archive::open(db.path()).unwrap();
    assert_eq!(archive.schema_version_found(), 0);
    assert_eq!(archive.count().unwrap(), 0);
    let mut e = episode(4, 9, 20);
    // Extreme but valid values survive exactly (-0.0 reads back as 0.0, which
    // compares equal).
    e.interactions[0].displacement = [f64::MIN_POSITIVE, -f64::MAX];
    e.interactions[1].yaw_change = -0.0;
    e.interactions[2].arc.omega = 1e-300;
    assert_eq!(archive.store(&e).unwrap(), StoreOutcome::Stored);
    assert_eq!(archive.count().unwrap(), 1);
    assert!(archive.contains(e.id).unwrap());
    assert!(!archive.contains(EpisodeId::new(4, 0, 10)).unwrap());
    let back = archive.get(e.id).unwrap().unwrap();
    assert_eq!(back, e);
    assert_eq!(
        back.interactions[0].displacement[1].to_bits(),
        (-f64::MAX).to_bits()
    );
    assert_eq!(archive.get(EpisodeId::new(1, 2, 3)).unwrap(), None);
    archive.verify().unwrap();
    // The file is a WAL-mode database marked as a colearn archive.
    let conn = rusqlite_connection(db.path());
    let mode: String = conn
        .query_row("PRAGMA journal_mode", [], |r| r.get(0))
        .unwrap();
    assert_eq!(mode, "wal");
    let app: i32 = conn
        .query_row("PRAGMA application_id", [], |r| r.get(0))
        .unwrap();
    assert_eq!(app, archive_proc::schema::APPLICATION_ID);
}

#[test]
fn storing_the_same_episode_twice_stores_it_once() {
    let db = TempDb::new("idempotent");
    let mut archive = Archive::open(db.path()).unwrap();
    let e = episode(1, 1, 12);
    assert_eq!(archive.store(&e).unwrap(), StoreOutcome::Stored);
    for _ in 0..3 {
        assert_eq!(archive.store(&e).unwrap(), StoreOutcome::AlreadyStored);
    }
    assert_eq!(archive.count().unwrap(), 1);
    assert_eq!(archive.episodes().unwrap(), vec![e.clone()]);
    // And after a reopen too (the robot retries after an archive restart).
    drop(archive);
    let mut archive = Archive::open(db.path()).unwrap();
    assert_eq!(archive.store(&e).unwrap(), StoreOutcome::AlreadyStored);
    assert_eq!(archive.count().unwrap(), 1);
}

#[test]
fn a_different_episode_under_a_stored_id_is_refused() {
    let db = TempDb::new("conflict");
    let mut archive = Archive::open(db.path()).unwrap();
    let e = episode(2, 5, 8);
    archive.store(&e).unwrap();
    let mut changed = e.clone();
    changed.interactions[3].displacement[0] += 1e-9;
    let mut shorter = e.clone();
    shorter.interactions.pop();
    let mut later = e.clone();
    later.recorded_at_ms += 1;
    for (offered, says) in [
        (changed, "interaction 3 differs"),
        (shorter, "8 interactions stored, 7 offered"),
        (later, "recorded at"),
    ] {
        match archive.store(&offered) {
            Err(err @ ArchiveError::Conflict { .. }) => {
                let message = err.to_string();
                assert!(message.contains(says), "{message}");
                assert!(message.contains(&e.id.to_string()), "{message}");
                assert!(
                    message.contains(&db.path().display().to_string()),
                    "{message}"
                );
            }
            other => panic!("{other:?}"),
        }
    }
    assert_eq!(archive.count().unwrap(), 1);
    assert_eq!(archive.get(e.id).unwrap(), Some(e));
}

#[test]
fn invalid_episodes_are_refused_and_nothing_is_written() {
    let db = TempDb::new("invalid");
    let mut archive = Archive::open(db.path()).unwrap();
    let mut nan = episode(1, 1, 4);
    nan.interactions[2].arc.phi = f64::NAN;
    let mut empty = episode(1, 2, 4);
    empty.interactions.clear();
    for (bad, expected) in [
        (nan, "interaction 2: phi is NaN"),
        (empty, "no interaction"),
    ] {
        let err = archive.store(&bad).unwrap_err();
        assert!(
            matches!(err, ArchiveError::InvalidEpisode { .. }),
            "{err:?}"
        );
        assert!(err.to_string().contains(expected), "{err}");
    }
    assert_eq!(archive.count().unwrap(), 0);
    // Nothing stored: the repertoire is not fixed by a refused episode.
    assert_eq!(archive.repertoire().unwrap(), None);
}

#[test]
fn an_archive_holds_one_repertoire() {
    let db = TempDb::new("repertoire");
    let mut archive = Archive::open(db.path()).unwrap();
    archive.store(&episode(1, 1, 3)).unwrap();
    let binding = archive.repertoire().unwrap().unwrap();
    assert_eq!((binding.id, binding.gaits), (REPERTOIRE, None));

    let mut other = episode(1, 2, 3);
    other.repertoire = RepertoireId(7);
    let err = archive.store(&other).unwrap_err();
    assert!(
        matches!(err, ArchiveError::WrongRepertoire { .. }),
        "{err:?}"
    );

    // Binding the gait count: stored gaits must fit, later ones are checked.
    let used = episode(1, 1, 3)
        .interactions
        .iter()
        .map(|x| x.gait)
        .max()
        .unwrap();
    assert!(matches!(
        archive.bind_repertoire(REPERTOIRE, used),
        Err(ArchiveError::Binding { .. })
    ));
    assert!(matches!(
        archive.bind_repertoire(RepertoireId(7), 753),
        Err(ArchiveError::Binding { .. })
    ));
    archive.bind_repertoire(REPERTOIRE, 753).unwrap();
    archive.bind_repertoire(REPERTOIRE, 753).unwrap();
    assert!(matches!(
        archive.bind_repertoire(REPERTOIRE, 754),
        Err(ArchiveError::Binding { .. })
    ));
    let mut far = episode(1, 3, 3);
    far.interactions[1].gait = 753;
    match archive.store(&far) {
        Err(ArchiveError::InvalidEpisode {
            source: EpisodeError::UnknownGait { gait: 753, .. },
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    drop(archive);
    // The binding is in the file.
    let archive = Archive::open(db.path()).unwrap();
    assert_eq!(archive.repertoire().unwrap().unwrap().gaits, Some(753));
}

#[test]
fn committed_episodes_survive_a_reopen() {
    let db = TempDb::new("reopen");
    let episodes: Vec<_> = (0..30).map(|i| episode(i % 3, u64::from(i), 20)).collect();
    {
        let mut archive = Archive::open(db.path()).unwrap();
        for e in &episodes {
            archive.store(e).unwrap();
        }
    }
    let archive = Archive::open_existing(db.path()).unwrap();
    assert_eq!(archive.schema_version_found(), archive_proc::SCHEMA_VERSION);
    assert_eq!(archive.episodes().unwrap(), episodes);
    archive.verify().unwrap();
}

#[test]
fn dropping_without_a_clean_close_loses_nothing_committed() {
    let db = TempDb::new("forget");
    let episodes: Vec<_> = (0..10).map(|i| episode(7, i, 20)).collect();
    let mut archive = Archive::open(db.path()).unwrap();
    for e in &episodes {
        archive.store(e).unwrap();
    }
    // No close, no checkpoint: the commits are only in the WAL.
    std::mem::forget(archive);
    assert!(db.sibling("-wal").exists());
    let archive = Archive::open(db.path()).unwrap();
    assert_eq!(archive.episodes().unwrap(), episodes);
}

#[test]
fn a_reader_sees_the_writer_s_commits_while_it_writes() {
    let db = TempDb::new("reader");
    let mut writer = Archive::open(db.path()).unwrap();
    writer.store(&episode(1, 0, 5)).unwrap();
    let reader = Archive::open_existing(db.path()).unwrap();
    assert_eq!(reader.count().unwrap(), 1);
    for i in 1..10 {
        writer.store(&episode(1, i, 5)).unwrap();
    }
    assert_eq!(reader.count().unwrap(), 10);
    assert_eq!(reader.episodes().unwrap(), writer.episodes().unwrap());
    reader.verify().unwrap();
    // A second connection can write too (serialised by SQLite), and the
    // idempotence holds across connections.
    let mut second = Archive::open(db.path()).unwrap();
    assert_eq!(
        second.store(&episode(1, 3, 5)).unwrap(),
        StoreOutcome::AlreadyStored
    );
    second.store(&episode(2, 0, 5)).unwrap();
    assert_eq!(writer.count().unwrap(), 11);
}

#[test]
fn many_episodes_list_in_upload_order() {
    let db = TempDb::new("order");
    let mut archive = Archive::open_with(
        db.path(),
        ArchiveOptions {
            durability: Durability::Normal,
            ..ArchiveOptions::default()
        },
    )
    .unwrap();
    // Ids deliberately not in upload order: robots interleave.
    let episodes: Vec<_> = (0..300u64)
        .map(|i| episode((i * 7 % 5) as u32, 1000 - i, 1 + (i as usize % 20)))
        .collect();
    for e in &episodes {
        assert_eq!(archive.store(e).unwrap(), StoreOutcome::Stored);
    }
    assert_eq!(archive.count().unwrap(), 300);
    assert_eq!(archive.episodes().unwrap(), episodes);
    let stats = archive.stats().unwrap();
    assert_eq!(stats.episodes, 300);
    assert_eq!(
        stats.interactions,
        episodes
            .iter()
            .map(|e| e.interactions.len() as u64)
            .sum::<u64>()
    );
    assert_eq!(
        stats.collisions,
        episodes.iter().map(|e| e.collisions() as u64).sum::<u64>()
    );
    assert_eq!(stats.robots.len(), 5);
    assert_eq!(stats.robots.iter().map(|r| r.1).sum::<u64>(), 300);
}

#[test]
fn export_writes_one_row_per_interaction() {
    let db = TempDb::new("export");
    let mut archive = Archive::open(db.path()).unwrap();
    let a = episode(3, 2, 2);
    let b = episode(1, 9, 1);
    archive.store(&a).unwrap();
    archive.store(&b).unwrap();
    let mut csv = Vec::new();
    assert_eq!(archive.export_csv(&mut csv).unwrap(), 3);
    let csv = String::from_utf8(csv).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 4);
    assert_eq!(lines[0], CSV_HEADER);
    let rows = [(&a, 0), (&a, 1), (&b, 0)];
    for (line, (e, i)) in lines[1..].iter().zip(rows) {
        let x = &e.interactions[i];
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), 11, "{line}");
        assert_eq!(fields[0], e.id.to_string());
        assert_eq!(fields[1], e.robot.to_string());
        assert_eq!(fields[2], i.to_string());
        assert_eq!(fields[3], x.gait.to_string());
        let numbers: Vec<f64> = fields[4..10].iter().map(|f| f.parse().unwrap()).collect();
        // Exact: the shortest round-trip form parses back to the same bits.
        assert_eq!(
            numbers,
            [
                x.displacement[0],
                x.displacement[1],
                x.yaw_change,
                x.arc.v,
                x.arc.omega,
                x.arc.phi
            ]
        );
        assert_eq!(fields[10], if x.collided { "1" } else { "0" });
    }
    // An empty archive exports just the header.
    let empty = TempDb::new("export-empty");
    let archive = Archive::open(empty.path()).unwrap();
    let mut csv = Vec::new();
    assert_eq!(archive.export_csv(&mut csv).unwrap(), 0);
    assert_eq!(String::from_utf8(csv).unwrap(), format!("{CSV_HEADER}\n"));
}

fn assert_names_file(err: &ArchiveError, db: &TempDb) {
    let message = err.to_string();
    assert!(
        message.starts_with(&db.path().display().to_string()),
        "{message}"
    );
}

#[test]
fn a_garbage_file_is_a_clear_error() {
    let db = TempDb::new("garbage");
    let garbage = b"this is not an SQLite database, just some text. ".repeat(200);
    std::fs::write(db.path(), &garbage).unwrap();
    for result in [Archive::open(db.path()), Archive::open_existing(db.path())] {
        let err = result.unwrap_err();
        assert!(matches!(err, ArchiveError::NotAnArchive { .. }), "{err:?}");
        assert_names_file(&err, &db);
        assert!(err.to_string().contains("not an SQLite database"), "{err}");
    }
    // Untouched.
    assert_eq!(std::fs::read(db.path()).unwrap(), garbage);
}

#[test]
fn a_truncated_file_is_a_clear_error() {
    let db = TempDb::new("truncated");
    {
        let mut archive = Archive::open(db.path()).unwrap();
        for i in 0..200 {
            archive.store(&episode(1, i, 20)).unwrap();
        }
    }
    // Closed cleanly: everything is in the main file, no WAL.
    assert!(!db.sibling("-wal").exists());
    let len = std::fs::metadata(db.path()).unwrap().len();
    assert!(len > 16 * 4096, "{len}");
    let file = std::fs::OpenOptions::new()
        .write(true)
        .open(db.path())
        .unwrap();
    file.set_len(len / 2 + 100).unwrap();
    drop(file);
    let err = Archive::open(db.path()).unwrap_err();
    assert!(matches!(err, ArchiveError::Corrupt { .. }), "{err:?}");
    assert_names_file(&err, &db);
    println!("{err}");
    // Without the check on open, the damage surfaces at the first read of it.
    let archive = Archive::open_with(
        db.path(),
        ArchiveOptions {
            verify_on_open: false,
            ..ArchiveOptions::default()
        },
    );
    if let Ok(archive) = archive {
        let err = archive.episodes().unwrap_err();
        assert!(matches!(err, ArchiveError::Corrupt { .. }), "{err:?}");
        assert_names_file(&err, &db);
    }
}

#[test]
fn other_files_are_refused_clearly() {
    // A missing file, when an archive is expected.
    let db = TempDb::new("missing");
    let err = Archive::open_existing(db.path()).unwrap_err();
    assert!(matches!(err, ArchiveError::Missing { .. }), "{err:?}");
    assert_names_file(&err, &db);
    assert!(!db.path().exists());
    // An empty file, likewise (and it becomes an archive when creating).
    std::fs::write(db.path(), b"").unwrap();
    let err = Archive::open_existing(db.path()).unwrap_err();
    assert!(matches!(err, ArchiveError::NotAnArchive { .. }), "{err:?}");
    Archive::open(db.path()).unwrap();
    Archive::open_existing(db.path()).unwrap();

    // Another application's SQLite database.
    let other = TempDb::new("foreign");
    {
        let conn = rusqlite_connection(other.path());
        conn.execute_batch("CREATE TABLE t (x INTEGER); INSERT INTO t VALUES (1);")
            .unwrap();
    }
    let err = Archive::open(other.path()).unwrap_err();
    assert!(matches!(err, ArchiveError::NotAnArchive { .. }), "{err:?}");
    assert!(err.to_string().contains("another application"), "{err}");

    // A directory.
    let dir = std::env::temp_dir();
    assert!(Archive::open(&dir).is_err());

    // An archive from a newer build.
    let newer = TempDb::new("newer");
    drop(Archive::open(newer.path()).unwrap());
    rusqlite_connection(newer.path())
        .execute("UPDATE schema_version SET version = 99", [])
        .unwrap();
    let err = Archive::open(newer.path()).unwrap_err();
    assert!(
        matches!(err, ArchiveError::SchemaTooNew { found: 99, .. }),
        "{err:?}"
    );
}

fn rusqlite_connection(path: &std::path::Path) -> rusqlite::Connection {
    rusqlite::Connection::open(path).unwrap()
}

#[test]
fn rows_that_break_the_invariants_are_errors_not_panics() {
    let db = TempDb::new("badrow");
    let mut archive = Archive::open(db.path()).unwrap();
    let e = episode(1, 1, 4);
    archive.store(&e).unwrap();
    // Another program deletes an interaction behind the archive's back.
    rusqlite_connection(db.path())
        .execute("DELETE FROM interactions WHERE idx = 2", [])
        .unwrap();
    for err in [
        archive.get(e.id).unwrap_err(),
        archive.episodes().unwrap_err(),
        archive.export_csv(std::io::sink()).unwrap_err(),
        archive.verify().unwrap_err(),
    ] {
        assert!(matches!(err, ArchiveError::BadRow { .. }), "{err:?}");
        assert_names_file(&err, &db);
    }
    // A re-upload of that episode is not silently "already stored".
    assert!(matches!(
        archive.store(&e),
        Err(ArchiveError::BadRow { .. })
    ));
}
