//! The uplink's zenoh side, on a thread of its own: a client session to the
//! archive, forwarding each spooled episode until the archive answers it
//! for good ([`crate::outbox`]'s rule), watching the archive's liveliness
//! token (its return flushes the outbox) and receiving the adaptation
//! systems (published, and the newest queried at start and at every
//! return), which the pump republishes on the robot's iceoryx2 service.
//!
//! Blocking calls are fine here: nothing of the robot's control loop waits
//! on this thread. Opening the session waits for the archive for as long as
//! it takes (the client retries the connection), while the pump goes on
//! answering the robot's processes from the spool.

use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use archive_link::{FleetKeys, LinkError, Security, Session, SystemMessage, UploadReply};
use crossbeam::channel::{Receiver, RecvTimeoutError, Sender};
use dynamics::EpisodeId;
use spool::Spool;
use zenoh::Wait as _;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;

use crate::outbox::{Action, Answer, Outbox};

/// The longest the thread sleeps before it looks at its inputs again.
const POLL: Duration = Duration::from_millis(20);

/// How long an upload waits for the archive's reply: its commit (an fsync)
/// and a round trip, with room for a loaded archive. A reply later than this
/// is a lost one; the episode is sent again and answered "already had".
pub const UPLOAD_TIMEOUT: Duration = Duration::from_secs(5);

/// Unanswered attempts, with the archive's token visible, before the
/// uplink warns that the archive may be refusing it.
const SILENT_WARNING: u32 = 3;

/// How long a latest-system query waits.
const LATEST_TIMEOUT: Duration = Duration::from_secs(2);

/// Where the link goes.
#[derive(Clone, Debug)]
pub struct LinkConfig {
    /// The archive's endpoint (`tls/host:7447`).
    pub endpoint: String,
    /// TLS with this robot's certificate, or plain TCP.
    pub security: Security,
    /// The fleet's keys.
    pub keys: FleetKeys,
    /// The robot this uplink carries.
    pub robot: u32,
}

/// From the pump to the link.
#[derive(Debug)]
pub enum ToLink {
    /// A spooled episode to forward.
    Forward(EpisodeId, Vec<u8>),
    /// Finish.
    Stop,
}

/// From the link to the pump.
#[derive(Debug)]
pub enum FromLink {
    /// The session to the archive is open.
    Connected,
    /// An adaptation system to republish (if newer than the last).
    System(SystemMessage),
    /// The archive's liveliness token appeared (`true`) or went (`false`).
    Archive(bool),
    /// An episode settled: the archive holds it (`None`), or refused it
    /// (the reason), after this many attempts, `round_trip` the last one's.
    Settled {
        /// The episode.
        id: EpisodeId,
        /// Refusal reason, if refused.
        refused: Option<String>,
        /// Attempts it took.
        attempts: u32,
        /// The last attempt's round trip.
        round_trip: Duration,
    },
}

/// Starts the link thread.
pub fn spawn(
    config: LinkConfig,
    spool: Spool,
    inbox: Receiver<ToLink>,
    outbox: Sender<FromLink>,
) -> Result<JoinHandle<Result<()>>> {
    std::thread::Builder::new()
        .name("zenoh-link".into())
        .spawn(move || {
            let _span = ipc_ports::log::process_span("uplink", config.robot).entered();
            run(&config, &spool, &inbox, &outbox)
        })
        .context("starting the link thread")
}

/// One upload attempt, blocking until its reply or [`UPLOAD_TIMEOUT`].
pub fn upload(session: &Session, key: &str, bytes: &[u8]) -> Answer {
    let replies = match session
        .get(key)
        .payload(bytes.to_vec())
        .congestion_control(CongestionControl::Block)
        .timeout(UPLOAD_TIMEOUT)
        .wait()
    {
        Ok(replies) => replies,
        Err(e) => return Answer::Silent(format!("the query failed: {e}")),
    };
    let mut answer = Answer::Silent("no reply".into());
    while let Ok(reply) = replies.recv() {
        let bytes = match reply.result() {
            Ok(sample) => sample.payload().to_bytes(),
            Err(error) => error.payload().to_bytes(),
        };
        answer = match UploadReply::decode(&bytes) {
            Ok(r) => match r.outcome() {
                Some(outcome) => Answer::Replied(outcome, r.reason),
                None => Answer::Silent("a reply with no outcome".into()),
            },
            Err(e) => Answer::Silent(e.to_string()),
        };
    }
    answer
}

/// The newest system the archive holds, if it answers with one.
pub fn latest_system(session: &Session, keys: &FleetKeys) -> Option<SystemMessage> {
    let replies = session
        .get(keys.latest_system())
        .timeout(LATEST_TIMEOUT)
        .wait()
        .ok()?;
    let mut newest: Option<SystemMessage> = None;
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result() {
            match SystemMessage::decode(&sample.payload().to_bytes()) {
                Ok(m) if newest.as_ref().is_none_or(|n| m.version > n.version) => newest = Some(m),
                Ok(_) => {}
                Err(e) => tracing::warn!(error = %e, "a latest-system reply that does not decode"),
            }
        }
    }
    newest
}

fn run(
    config: &LinkConfig,
    spool: &Spool,
    inbox: &Receiver<ToLink>,
    to_pump: &Sender<FromLink>,
) -> Result<()> {
    let zenoh_config = archive_link::uplink_config(&config.endpoint, &config.security)?;
    tracing::info!(endpoint = config.endpoint, "connecting to the archive");
    let session = archive_link::open(zenoh_config)?;
    let keys = &config.keys;
    let liveliness = session
        .liveliness()
        .declare_subscriber(keys.alive())
        .history(true)
        .wait()
        .map_err(LinkError::zenoh("watching the archive's liveliness"))?;
    // Systems go to the pump straight from zenoh's callback: a learner
    // should not wait for this thread's next look.
    let systems_to_pump = to_pump.clone();
    let _systems = session
        .declare_subscriber(keys.systems())
        .callback(
            move |sample| match SystemMessage::decode(&sample.payload().to_bytes()) {
                Ok(system) => {
                    let _ = systems_to_pump.send(FromLink::System(system));
                }
                Err(e) => tracing::warn!(error = %e, "a published system that does not decode"),
            },
        )
        .wait()
        .map_err(LinkError::zenoh("subscribing to the systems"))?;
    tracing::info!(zid = %session.zid(), "connected");
    let _ = to_pump.send(FromLink::Connected);
    let mut outbox = Outbox::default();
    // Whether the archive's token is visible: silence while it is means
    // the archive refuses to hear this robot (its access rules) or is
    // overloaded, not that it is away.
    let mut archive_up = false;
    let send = |message| to_pump.send(message).is_ok();
    if let Some(system) = latest_system(&session, keys) {
        send(FromLink::System(system));
    }
    loop {
        let now = Instant::now();
        let wait = outbox
            .next_wake()
            .map_or(POLL, |t| t.saturating_duration_since(now))
            .min(POLL);
        let first = match inbox.recv_timeout(wait) {
            Ok(message) => Some(message),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => return Ok(()),
        };
        for message in first.into_iter().chain(inbox.try_iter()) {
            match message {
                ToLink::Forward(id, bytes) => outbox.push(id, bytes, Instant::now()),
                ToLink::Stop => return Ok(()),
            }
        }
        while let Ok(Some(sample)) = liveliness.try_recv() {
            let up = sample.kind() == SampleKind::Put;
            archive_up = up;
            tracing::info!(
                up,
                waiting = outbox.len(),
                "the archive's liveliness changed"
            );
            if up {
                outbox.archive_back(Instant::now());
                if let Some(system) = latest_system(&session, keys) {
                    send(FromLink::System(system));
                }
            }
            send(FromLink::Archive(up));
        }
        // Forward what is due, lowest id first; after a failure the rest
        // wait (the archive is likely away for them too).
        while let Some((id, bytes)) = outbox.next_due(Instant::now()) {
            let sent = Instant::now();
            let answer = upload(&session, &keys.episode(config.robot, id), bytes);
            let round_trip = sent.elapsed();
            let attempts = outbox.attempts(id).unwrap_or(0) + 1;
            match outbox.answer(id, answer.clone(), Instant::now()) {
                Action::Forget => {
                    if let Err(e) = spool.forget(id) {
                        tracing::error!(%id, error = %e, "cannot remove a stored episode from the spool; it will be sent again and answered already-had");
                    }
                    tracing::info!(%id, attempts, round_trip_ms = round_trip.as_secs_f64() * 1e3, "episode forwarded");
                    send(FromLink::Settled {
                        id,
                        refused: None,
                        attempts,
                        round_trip,
                    });
                }
                Action::SetAside(reason) => {
                    let kept = spool.set_aside(id);
                    tracing::warn!(%id, reason, kept = ?kept.as_ref().map(|p| p.display().to_string()), "the archive refused an episode; its file is set aside");
                    send(FromLink::Settled {
                        id,
                        refused: Some(reason),
                        attempts,
                        round_trip,
                    });
                }
                Action::RetryAt(at) => {
                    if archive_up
                        && attempts == SILENT_WARNING
                        && matches!(answer, Answer::Silent(_))
                    {
                        tracing::warn!(
                            %id,
                            attempts,
                            robot = config.robot,
                            "the archive is up but has not answered this upload: it refuses this robot's \
                             uploads (its access rules: is this certificate robot-{}'s?) or is overloaded",
                            config.robot
                        );
                    }
                    tracing::debug!(%id, ?answer, retry_in_ms = at.saturating_duration_since(Instant::now()).as_millis(), "upload not answered; retrying later");
                    break;
                }
            }
        }
    }
}
