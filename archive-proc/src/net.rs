//! The archive on the network (`archive-proc serve --zenoh-listen`): one
//! zenoh session in router mode beside the local iceoryx2 service, for
//! robots on other hosts (their `uplink-proc`s).
//!
//! - Uploads: a queryable on every robot's upload key. Each query is decided
//!   by [`crate::serve::handle_episode`], the local service's rule, on a
//!   connection of this thread's own, and answered only after the commit.
//!   The robot's name in the key must be the episode's robot; the access
//!   rules let a robot's certificate query only under its own name.
//! - A liveliness token while the archive is up: an uplink flushes its spool
//!   when it appears.
//! - The adaptation systems, published as the clustering makes them
//!   (congestion control Block: a learner must not miss one for a full
//!   queue), and a queryable answering the newest, for a learner that joins
//!   late or comes back.
//!
//! The uploads are served on a thread of their own (zenoh's queue is read
//! there), so a robot far away is answered as soon as its commit is done,
//! not at the local service's next wake-up; what was decided reaches the
//! serve loop as [`NetEvent`]s (counts, logs, the clustering's trigger).

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

use anyhow::{Context, Result};
use archive_link::{FleetKeys, Security, SystemMessage, UploadReply};
use crossbeam::channel::{Receiver, Sender};
use ipc_types::UploadOutcome;
use zenoh::Wait as _;
use zenoh::qos::CongestionControl;

use crate::Archive;
use crate::serve::{Handled, handle_episode};

/// How long the upload thread waits for a query before it looks at its
/// stop flag.
const POLL: Duration = Duration::from_millis(100);

/// What the network side is asked to do.
#[derive(Clone, Debug)]
pub struct NetConfig {
    /// The endpoints to listen on (`tls/0.0.0.0:7447`, or `tcp/...` when
    /// insecure), one per address served.
    pub listen: Vec<String>,
    /// TLS with the fleet's certificates, or plain TCP.
    pub security: Security,
    /// The fleet's keys.
    pub keys: FleetKeys,
    /// The robots with an access rule (the fleet's certificates' robots).
    pub robots: Vec<u32>,
    /// Fault injection for tests: the replies to the first this many
    /// uploads that store an episode are dropped after the commit, as if
    /// the link had failed between the two.
    pub drop_replies_after_commit: u32,
}

/// One upload the network side decided.
#[derive(Debug)]
pub struct NetEvent {
    /// What was decided.
    pub handled: Handled,
    /// The robot the key named.
    pub robot: u32,
    /// Whether the reply was dropped (fault injection).
    pub reply_dropped: bool,
}

/// The running network side.
pub struct NetArchive {
    session: archive_link::Session,
    // Held for the token's lifetime: dropped, it is undeclared.
    _alive: zenoh::liveliness::LivelinessToken,
    systems: zenoh::pubsub::Publisher<'static>,
    latest: Arc<Mutex<Option<Vec<u8>>>>,
    events: Receiver<NetEvent>,
    stop: Arc<AtomicBool>,
    uploads: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for NetArchive {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NetArchive")
            .field("zid", &self.session.zid())
            .finish_non_exhaustive()
    }
}

impl NetArchive {
    /// Opens the session, declares the queryables, the publisher and the
    /// liveliness token, and starts serving uploads into the archive file
    /// `db` (which must exist: the serve loop created it).
    pub fn start(db: &Path, config: &NetConfig) -> Result<Self> {
        let archive = Archive::open(db)?;
        let zenoh_config = archive_link::archive_config(
            &config.listen,
            &config.security,
            &config.keys,
            &config.robots,
        )?;
        let session = archive_link::open(zenoh_config)
            .with_context(|| format!("listening on {}", config.listen.join(", ")))?;
        let keys = config.keys.clone();
        let uploads = session
            .declare_queryable(keys.all_episodes())
            .wait()
            .map_err(archive_link::LinkError::zenoh(
                "declaring the upload queryable",
            ))?;
        let latest: Arc<Mutex<Option<Vec<u8>>>> = Arc::default();
        let held = latest.clone();
        let latest_key = keys.latest_system();
        session
            .declare_queryable(keys.latest_system())
            .callback(move |query| {
                let bytes = held.lock().map(|l| l.clone()).unwrap_or(None);
                // No system yet: no reply; the learner's query ends empty.
                if let Some(bytes) = bytes
                    && let Err(e) = query.reply(&latest_key, bytes).wait()
                {
                    tracing::warn!(error = %e, "cannot answer a latest-system query");
                }
            })
            .background()
            .wait()
            .map_err(archive_link::LinkError::zenoh(
                "declaring the latest-system queryable",
            ))?;
        let systems = session
            .declare_publisher(keys.systems())
            // Reliable is zenoh's default; Block waits for a full queue
            // rather than dropping a system.
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(archive_link::LinkError::zenoh(
                "declaring the systems publisher",
            ))?;
        let alive = session
            .liveliness()
            .declare_token(keys.alive())
            .wait()
            .map_err(archive_link::LinkError::zenoh(
                "declaring the liveliness token",
            ))?;
        let (tx, events) = crossbeam::channel::unbounded();
        let stop = Arc::new(AtomicBool::new(false));
        let thread_stop = stop.clone();
        let drops = config.drop_replies_after_commit;
        let uploads = std::thread::Builder::new()
            .name("zenoh-uploads".into())
            .spawn(move || {
                let _span = ipc_ports::log::process_span("archive", 0).entered();
                serve_uploads(archive, &uploads, &keys, &tx, &thread_stop, drops)
            })
            .context("starting the upload thread")?;
        tracing::info!(
            endpoints = config.listen.join(", "),
            fleet = config.keys.fleet(),
            tls = matches!(config.security, Security::MutualTls(_)),
            robots = config.robots.len(),
            zid = %session.zid(),
            "serving uploads over zenoh"
        );
        Ok(Self {
            session,
            _alive: alive,
            systems,
            latest,
            events,
            stop,
            uploads: Some(uploads),
        })
    }

    /// The uploads decided since the last call.
    pub fn events(&self) -> impl Iterator<Item = NetEvent> + '_ {
        self.events.try_iter()
    }

    /// Publishes a system to the robots and keeps it as the newest.
    pub fn publish(&self, system: &SystemMessage) -> Result<()> {
        let bytes = system.encode();
        if let Ok(mut latest) = self.latest.lock() {
            *latest = Some(bytes.clone());
        }
        self.systems
            .put(bytes)
            .wait()
            .map_err(archive_link::LinkError::zenoh(
                "publishing an adaptation system",
            ))?;
        Ok(())
    }

    /// Whether the upload thread is still serving (it ends only on a
    /// fault, which it logged).
    pub fn is_serving(&self) -> bool {
        self.uploads.as_ref().is_some_and(|t| !t.is_finished())
    }
}

impl Drop for NetArchive {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.uploads.take() {
            let _ = thread.join();
        }
        if let Err(e) = self.session.close().wait() {
            tracing::warn!(error = %e, "closing the zenoh session");
        }
    }
}

/// The upload thread: decides each query in turn until `stop`.
fn serve_uploads(
    mut archive: Archive,
    queryable: &zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
    keys: &FleetKeys,
    events: &Sender<NetEvent>,
    stop: &AtomicBool,
    mut drops: u32,
) {
    while !stop.load(Ordering::Relaxed) {
        let query = match queryable.recv_timeout(POLL) {
            Ok(Some(query)) => query,
            Ok(None) => continue,
            Err(e) => {
                tracing::error!(error = %e, "the upload queryable closed; no more network uploads");
                return;
            }
        };
        let key = query.key_expr().as_str().to_owned();
        let Some((robot, id)) = keys.parse_episode(&key) else {
            // A wildcard or malformed key (the queryable's own key matches
            // `*` segments): not an upload of one episode.
            let reply =
                UploadReply::new(UploadOutcome::Rejected, format!("{key} names no episode"));
            tracing::warn!(key, "upload refused: the key names no episode");
            let _ = query.reply_err(reply.encode()).wait();
            continue;
        };
        let payload = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        let handled = handle_episode(&mut archive, id, robot, &payload);
        let reply_dropped = handled.outcome == UploadOutcome::Stored && drops > 0;
        if reply_dropped {
            drops -= 1;
            // The query goes without a reply: the uplink sees none and
            // retries, and must be told "already had".
            drop(query);
        } else {
            let reply = UploadReply::new(handled.outcome, handled.reason.clone());
            if let Err(e) = query.reply(&key, reply.encode()).wait() {
                tracing::warn!(%id, robot, error = %e, "cannot send an upload's reply; the uplink retries");
            }
        }
        if events
            .send(NetEvent {
                handled,
                robot,
                reply_dropped,
            })
            .is_err()
        {
            return;
        }
    }
}
