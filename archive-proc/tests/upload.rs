//! Episode upload: the decision for one request ([`handle_upload`], no IPC).
//! The real `archive-proc serve` answering over iceoryx2 is tested by the
//! multi-process tests at the root (`tests/tests/archive_upload.rs`).

use archive_proc::Archive;
use archive_proc::serve::handle_upload;
use dynamics::Episode;
use ipc_types::{EpisodeUploadHeader, MessageHeader, UploadOutcome, split_episode_id};
use tests::archive_fixtures::{TempDb, episode};

fn request(e: &Episode) -> (EpisodeUploadHeader, Vec<u8>) {
    let bytes = postcard::to_allocvec(e).unwrap();
    let header = EpisodeUploadHeader {
        header: MessageHeader::new(e.robot, 0, 0, 0),
        episode_id: split_episode_id(e.id.0),
        payload_len: bytes.len() as u32,
        attempt: 1,
    };
    (header, bytes)
}

#[test]
fn an_upload_is_stored_once_and_bad_ones_are_rejected() {
    let db = TempDb::new("handle");
    let mut archive = Archive::open(db.path()).unwrap();
    let e = episode(4, 1, 12);
    let (header, bytes) = request(&e);

    let first = handle_upload(&mut archive, &header, &bytes);
    assert_eq!(first.outcome, UploadOutcome::Stored, "{}", first.reason);
    let again = handle_upload(&mut archive, &header, &bytes);
    assert_eq!(again.outcome, UploadOutcome::AlreadyStored);
    assert_eq!(archive.count().unwrap(), 1);
    assert_eq!(archive.get(e.id).unwrap(), Some(e.clone()));

    // Truncated: the header's length does not match.
    let cut = handle_upload(&mut archive, &header, &bytes[..bytes.len() - 3]);
    assert_eq!(cut.outcome, UploadOutcome::Rejected);
    assert!(cut.reason.contains("announces"), "{}", cut.reason);
    // Garbage of the announced length.
    let garbage = vec![0xff; bytes.len()];
    let bad = handle_upload(&mut archive, &header, &garbage);
    assert_eq!(bad.outcome, UploadOutcome::Rejected);
    // Trailing bytes after a valid episode.
    let mut long = bytes.clone();
    long.push(0);
    let long_header = EpisodeUploadHeader {
        payload_len: long.len() as u32,
        ..header
    };
    let trailing = handle_upload(&mut archive, &long_header, &long);
    assert_eq!(trailing.outcome, UploadOutcome::Rejected);
    assert!(trailing.reason.contains("after the episode"));
    // The header names another episode than the payload holds.
    let other = EpisodeUploadHeader {
        episode_id: split_episode_id(e.id.0 + 1),
        ..header
    };
    assert_eq!(
        handle_upload(&mut archive, &other, &bytes).outcome,
        UploadOutcome::Rejected
    );
    // Another episode under a stored id: a conflict, never merged.
    let mut changed = e.clone();
    changed.interactions[0].gait += 1;
    let (h, b) = request(&changed);
    let conflict = handle_upload(&mut archive, &h, &b);
    assert_eq!(conflict.outcome, UploadOutcome::Rejected);
    // A NaN inside the episode.
    let mut nan = episode(4, 2, 3);
    nan.interactions[1].displacement[0] = f64::NAN;
    let (h, b) = request(&nan);
    assert_eq!(
        handle_upload(&mut archive, &h, &b).outcome,
        UploadOutcome::Rejected
    );
    assert_eq!(archive.count().unwrap(), 1);
    assert_eq!(archive.get(e.id).unwrap(), Some(e));
}
