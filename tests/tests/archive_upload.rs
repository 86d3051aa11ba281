//! The real `archive-proc serve` answering a robot's [`Uploader`] over
//! iceoryx2, including an archive that starts only after the upload was sent.

use std::process::{Child, Command};
use std::time::{Duration, Instant};

use archive_proc::Archive;
use dynamics::Episode;
use ipc_ports::Ports;
use ipc_ports::upload::{UPLOADS_IN_FLIGHT, UploadAnswer, Uploader};
use ipc_types::{ServiceNames, UploadOutcome};
use tests::archive_fixtures::{REPERTOIRE, TempDb, episode};

/// `archive-proc serve`, stopped with SIGTERM when dropped.
struct Server(Child);

impl Server {
    fn start(db: &TempDb, namespace: &str) -> Self {
        let child = Command::new(tests::binary("archive-proc"))
            .args(["serve", "--namespace", namespace, "--db"])
            .arg(db.path())
            .spawn()
            .unwrap();
        Self(child)
    }

    fn stop(mut self) -> std::process::ExitStatus {
        // SAFETY: kill(2) on our own, not yet reaped child.
        unsafe {
            libc::kill(self.0.id() as i32, libc::SIGTERM);
        }
        self.0.wait().unwrap()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn poll_until(uploader: &mut Uploader, answers: &mut Vec<UploadAnswer>, n: usize) {
    let start = Instant::now();
    while answers.len() < n {
        uploader.poll(answers).unwrap();
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "only {} of {n} answers in 30 s",
            answers.len()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn the_archive_process_stores_uploads_even_when_it_starts_after_them() {
    let db = TempDb::new("serve");
    let namespace = format!("colearn-test-upload-{}", std::process::id());
    let ports = Ports::new(ServiceNames::new(&namespace, 7)).unwrap();
    let mut uploader = Uploader::new(&ports).unwrap();
    let mut answers = Vec::new();

    // The archive is down: the episodes wait on the robot, sent and resent.
    let episodes: Vec<Episode> = (0..6).map(|i| episode(7, i, 5 + i as usize)).collect();
    for (i, e) in episodes.iter().enumerate() {
        uploader.submit(e.id.0, i as u64, postcard::to_allocvec(e).unwrap());
    }
    let down_until = Instant::now() + Duration::from_millis(400);
    while Instant::now() < down_until {
        uploader.poll(&mut answers).unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(answers.is_empty());
    assert_eq!(uploader.pending(), 6);

    // The archive comes up: every episode is stored, each once.
    let server = Server::start(&db, &namespace);
    poll_until(&mut uploader, &mut answers, 6);
    assert_eq!(uploader.pending(), 0);
    for a in &answers {
        assert_eq!(a.outcome, UploadOutcome::Stored, "{a:?}");
    }
    // Those in flight while the archive was down were sent again when it came up.
    let resent = answers.iter().filter(|a| a.attempts >= 2).count();
    assert!(resent >= UPLOADS_IN_FLIGHT, "{answers:?}");
    // A robot that did not hear the answer sends again: answered, not stored twice.
    uploader.submit(
        episodes[2].id.0,
        2,
        postcard::to_allocvec(&episodes[2]).unwrap(),
    );
    let mut again = Vec::new();
    poll_until(&mut uploader, &mut again, 1);
    assert_eq!(again[0].outcome, UploadOutcome::AlreadyStored);
    // An episode of another repertoire after the first fixed it: rejected.
    let mut foreign = episode(7, 99, 3);
    foreign.repertoire = dynamics::RepertoireId(REPERTOIRE.0 + 1);
    uploader.submit(foreign.id.0, 99, postcard::to_allocvec(&foreign).unwrap());
    let mut refused = Vec::new();
    poll_until(&mut uploader, &mut refused, 1);
    assert_eq!(refused[0].outcome, UploadOutcome::Rejected);

    assert!(server.stop().success());
    let archive = Archive::open_existing(db.path()).unwrap();
    assert_eq!(archive.count().unwrap(), 6);
    for e in &episodes {
        assert_eq!(archive.get(e.id).unwrap().as_ref(), Some(e));
    }
}
