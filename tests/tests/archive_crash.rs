//! A writer killed mid-way (SIGKILL, no clean close, possibly inside a
//! transaction) loses no episode whose store() had returned, and leaves no
//! episode twice or half-written.
//!
//! The writer is the `archive-crash-writer` binary of this crate: it stores
//! episodes in a loop and prints `STORED <id>` after each store() returns
//! (the robot's answer); the test reads those lines, kills the writer at
//! some point and reopens.

use archive_proc::{Archive, StoreOutcome};
use dynamics::EpisodeId;
use std::collections::HashSet;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use tests::archive_fixtures::{TempDb, episode};

fn crash_after(db: &TempDb, acknowledgements: usize) -> Vec<EpisodeId> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_archive-crash-writer"))
        .arg(db.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let mut acked = Vec::new();
    let read_ack = |line: std::io::Result<String>, acked: &mut Vec<EpisodeId>| {
        let line = line.unwrap();
        if let Some(rest) = line.strip_prefix("STORED ") {
            let id = rest.split(' ').next().unwrap_or_default();
            acked.push(id.parse::<EpisodeId>().unwrap());
        }
    };
    while acked.len() < acknowledgements {
        match lines.next() {
            Some(line) => read_ack(line, &mut acked),
            None => panic!("the child stopped after {} answers", acked.len()),
        }
    }
    // SIGKILL: the writer is most likely inside its next transaction.
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success());
    // The answers it gave before dying, still in the pipe.
    for line in lines {
        read_ack(line, &mut acked);
    }
    acked
}

#[test]
fn a_killed_writer_loses_nothing_it_acknowledged() {
    let db = TempDb::new("crash");
    let mut acked_all: HashSet<EpisodeId> = HashSet::new();
    // Kill a writer, then a second one that resumes on the file the first
    // left (re-storing the first's episodes, as retrying robots would).
    for (round, n) in [(0, 40), (1, 70)] {
        acked_all.extend(crash_after(&db, n));
        let archive = Archive::open(db.path()).unwrap();
        archive.verify().unwrap();
        let stored = archive.episodes().unwrap();
        let ids: Vec<EpisodeId> = stored.iter().map(|e| e.id).collect();
        let unique: HashSet<EpisodeId> = ids.iter().copied().collect();
        assert_eq!(
            unique.len(),
            ids.len(),
            "round {round}: an episode stored twice"
        );
        for id in &acked_all {
            assert!(unique.contains(id), "round {round}: acknowledged {id} lost");
        }
        // The writer stores episodes 0, 1, 2, ... in order: what is stored is
        // a prefix, at most one longer than what was acknowledged (the one
        // committed when the kill came, before its answer was printed).
        let sequences: Vec<u64> = stored.iter().map(|e| e.id.sequence()).collect();
        assert_eq!(sequences, (0..stored.len() as u64).collect::<Vec<_>>());
        assert!(
            stored.len() <= acked_all.len() + 1,
            "round {round}: {} stored, {} acknowledged",
            stored.len(),
            acked_all.len()
        );
        // Every stored episode is whole and as written.
        for e in &stored {
            assert_eq!(*e, episode(e.robot, e.id.sequence(), 20));
        }
        drop(archive);
        // The robots retry what was not answered: the stored one is answered
        // AlreadyStored, nothing is duplicated.
        let mut archive = Archive::open(db.path()).unwrap();
        for e in &stored {
            assert_eq!(archive.store(e).unwrap(), StoreOutcome::AlreadyStored);
        }
        assert_eq!(archive.count().unwrap(), stored.len() as u64);
    }
}
