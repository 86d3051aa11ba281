//! Episode upload over iceoryx2 request-response: the robot's side
//! ([`Uploader`]: keeps every episode until the archive has answered it,
//! resending until then) and the archive's side ([`UploadServer`]).
//!
//! The protocol is at-least-once delivery to an idempotent store: a request
//! can be lost (no archive yet, an archive that died holding it, a full
//! buffer), so the robot resends what is unanswered; the archive stores by
//! episode id, so a duplicate is answered [`UploadOutcome::AlreadyStored`].
//! Together: every episode stored exactly once. The payload is opaque bytes
//! here (the episode, postcard-encoded, by the caller).

use std::time::{Duration, Instant};

use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use ipc_types::{
    EpisodeUploadHeader, MessageHeader, UploadOutcome, UploadReceipt, join_episode_id,
    split_episode_id,
};

use crate::{Error, Ports, Result, Service, service_name};

/// Upload requests a robot has in flight at once; the rest wait their turn.
pub const UPLOADS_IN_FLIGHT: usize = 4;
/// Clients (robots) the upload service admits.
pub const MAX_UPLOAD_CLIENTS: usize = 32;
/// Processes that may open the upload service (robots, the archive, tools).
pub const MAX_UPLOAD_NODES: usize = 64;
/// An unanswered request is sent again after this long: long enough for an
/// archive's durable commit (milliseconds), short enough to notice promptly
/// a request dropped on the way.
pub const RESEND_AFTER: Duration = Duration::from_secs(1);
/// A request that reached no archive (none was up, or it died holding the
/// request) is sent again after this long.
pub const RESEND_LOST_AFTER: Duration = Duration::from_millis(100);
/// Bytes the first upload buffer holds; larger episodes grow it.
const INITIAL_UPLOAD_BYTES: usize = 16 * 1024;

type UploadClient = Client<Service, [u8], EpisodeUploadHeader, UploadReceipt, ()>;
type UploadPending = PendingResponse<Service, [u8], EpisodeUploadHeader, UploadReceipt, ()>;
/// The archive's upload port.
pub type UploadServerPort = Server<Service, [u8], EpisodeUploadHeader, UploadReceipt, ()>;

fn upload_service(
    ports: &Ports,
) -> Result<
    iceoryx2::service::port_factory::request_response::PortFactory<
        Service,
        [u8],
        EpisodeUploadHeader,
        UploadReceipt,
        (),
    >,
> {
    let name = service_name(&ports.names().episode_upload())?;
    ports
        .node()
        .service_builder(&name)
        .request_response::<[u8], UploadReceipt>()
        .request_user_header::<EpisodeUploadHeader>()
        .max_clients(MAX_UPLOAD_CLIENTS)
        .max_nodes(MAX_UPLOAD_NODES)
        .max_active_requests_per_client(UPLOADS_IN_FLIGHT)
        .open_or_create()
        .map_err(|e| Error::service("episode upload", e))
}

fn archive_wake_service(
    ports: &Ports,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Service>> {
    let name = service_name(&ports.names().archive_wake())?;
    ports
        .node()
        .service_builder(&name)
        .event()
        .max_nodes(MAX_UPLOAD_NODES)
        .max_notifiers(MAX_UPLOAD_CLIENTS)
        .open_or_create()
        .map_err(|e| Error::service("archive's wake-up", e))
}

/// An episode the archive has answered.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct UploadAnswer {
    /// The episode.
    pub id: u128,
    /// What the archive did.
    pub outcome: UploadOutcome,
    /// Requests sent for it, the answered one included.
    pub attempts: u32,
    /// From the first request to the answer.
    pub waited: Duration,
}

struct Upload {
    id: u128,
    episode_index: u64,
    bytes: Vec<u8>,
    attempts: u32,
    first_sent: Option<Instant>,
    in_flight: Option<(UploadPending, Instant)>,
    not_before: Instant,
}

/// The robot's side: episodes waiting for the archive's answer.
///
/// [`Uploader::submit`] takes an episode; [`Uploader::poll`] (call it often:
/// it does not block) sends what has no request in flight, collects answers,
/// and resends a request that found no archive, lost its archive, or waited
/// [`RESEND_AFTER`]. An episode leaves the uploader only with a final answer
/// (stored, already stored, or rejected); [`UploadOutcome::RetryLater`] keeps
/// it. The caller keeps its own durable copy until then (see sim-proc's spool).
pub struct Uploader {
    client: UploadClient,
    wake_archive: Notifier<Service>,
    robot: u32,
    sequence: u64,
    uploads: Vec<Upload>,
}

impl std::fmt::Debug for Uploader {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Uploader")
            .field("robot", &self.robot)
            .field("pending", &self.uploads.len())
            .finish_non_exhaustive()
    }
}

impl Uploader {
    /// A client of `ports`' namespace's upload service.
    pub fn new(ports: &Ports) -> Result<Self> {
        let client = upload_service(ports)?
            .client_builder()
            .initial_max_slice_len(INITIAL_UPLOAD_BYTES)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(Error::port("episode upload client"))?;
        let wake_archive = archive_wake_service(ports)?
            .notifier_builder()
            .create()
            .map_err(Error::port("archive's wake-up notifier"))?;
        Ok(Self {
            client,
            wake_archive,
            robot: ports.names().robot_id(),
            sequence: 0,
            uploads: Vec::new(),
        })
    }

    /// Queues episode `id` (the robot's `episode_index`-th of the run),
    /// encoded as `bytes`, for upload. Submitting an id already pending
    /// does nothing.
    pub fn submit(&mut self, id: u128, episode_index: u64, bytes: Vec<u8>) {
        if self.uploads.iter().any(|u| u.id == id) {
            return;
        }
        self.uploads.push(Upload {
            id,
            episode_index,
            bytes,
            attempts: 0,
            first_sent: None,
            in_flight: None,
            not_before: Instant::now(),
        });
    }

    /// Episodes without a final answer.
    pub fn pending(&self) -> usize {
        self.uploads.len()
    }

    /// Collects answers into `answers` and (re)sends what needs it. Errors
    /// only if the transport itself fails (not when no archive is up).
    pub fn poll(&mut self, answers: &mut Vec<UploadAnswer>) -> Result<()> {
        let now = Instant::now();
        let mut i = 0;
        while i < self.uploads.len() {
            let u = &mut self.uploads[i];
            let mut finished = None;
            if let Some((pending, sent_at)) = &u.in_flight {
                let sent_at = *sent_at;
                let mut retry_later = false;
                while let Some(response) = pending.receive()? {
                    let r = *response.payload();
                    if join_episode_id(r.episode_id) != u.id {
                        continue;
                    }
                    match r.outcome() {
                        Some(UploadOutcome::RetryLater) => retry_later = true,
                        Some(o) => finished = Some(o),
                        // Garbage: treated as no answer; the timeout resends.
                        None => {}
                    }
                }
                // An archive gone (or never there) cannot answer this request.
                let lost = !pending.is_connected() && !pending.has_response();
                let age = now.duration_since(sent_at);
                if finished.is_none() && (age >= RESEND_AFTER || (lost && age >= RESEND_LOST_AFTER))
                {
                    u.in_flight = None;
                }
                if retry_later {
                    u.in_flight = None;
                    u.not_before = now + RESEND_AFTER;
                }
            }
            if let Some(outcome) = finished {
                let u = self.uploads.swap_remove(i);
                answers.push(UploadAnswer {
                    id: u.id,
                    outcome,
                    attempts: u.attempts,
                    waited: u.first_sent.map_or(Duration::ZERO, |t| now - t),
                });
                continue;
            }
            i += 1;
        }
        // Send what has no request in flight, up to the in-flight limit.
        let in_flight = self
            .uploads
            .iter()
            .filter(|u| u.in_flight.is_some())
            .count();
        let free = UPLOADS_IN_FLIGHT.saturating_sub(in_flight);
        let due: Vec<usize> = self
            .uploads
            .iter()
            .enumerate()
            .filter(|(_, u)| u.in_flight.is_none() && u.not_before <= now)
            .map(|(i, _)| i)
            .take(free)
            .collect();
        let mut sent_any = false;
        for i in due {
            let sequence = self.sequence;
            let robot = self.robot;
            let u = &mut self.uploads[i];
            let payload_len =
                u32::try_from(u.bytes.len()).map_err(|_| Error::TooLarge { len: u.bytes.len() })?;
            let mut request = self
                .client
                .loan_slice_uninit(u.bytes.len())?
                .write_from_slice(&u.bytes);
            u.attempts += 1;
            *request.user_header_mut() = EpisodeUploadHeader {
                header: MessageHeader::new(robot, u.episode_index, 0, sequence),
                episode_id: split_episode_id(u.id),
                payload_len,
                attempt: u.attempts,
            };
            let pending = request.send()?;
            self.sequence += 1;
            u.first_sent.get_or_insert(now);
            u.in_flight = Some((pending, now));
            sent_any = true;
        }
        if sent_any {
            // No listener (no archive) is not an error: the resend covers it.
            let _ = self.wake_archive.notify();
        }
        Ok(())
    }
}

/// The archive's side: takes upload requests and answers each.
pub struct UploadServer {
    server: UploadServerPort,
    wake: Listener<Service>,
    sequence: u64,
}

impl std::fmt::Debug for UploadServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("UploadServer").finish_non_exhaustive()
    }
}

/// One upload request, as the archive sees it.
#[derive(Debug)]
pub struct UploadRequest<'a> {
    /// The request's header.
    pub header: EpisodeUploadHeader,
    /// The encoded episode.
    pub payload: &'a [u8],
}

impl UploadServer {
    /// The upload server of `ports`' namespace.
    pub fn new(ports: &Ports) -> Result<Self> {
        let server = upload_service(ports)?
            .server_builder()
            .create()
            .map_err(Error::port("episode upload server"))?;
        let wake = archive_wake_service(ports)?
            .listener_builder()
            .create()
            .map_err(Error::port("archive's wake-up listener"))?;
        Ok(Self {
            server,
            wake,
            sequence: 0,
        })
    }

    /// Sleeps until a robot sends an upload or `timeout` passes; false on
    /// timeout (or a signal).
    pub fn wait(&self, timeout: Duration) -> Result<bool> {
        crate::sleep_until_woken(&self.wake, timeout)
    }

    /// Answers every waiting request with `handle`'s outcome, which must be
    /// final when it returns (for a store: committed). Returns how many
    /// requests were answered.
    pub fn serve_pending(
        &mut self,
        mut handle: impl FnMut(&UploadRequest<'_>) -> UploadOutcome,
    ) -> Result<usize> {
        let mut answered = 0;
        while let Some(active) = self.server.receive()? {
            let request = UploadRequest {
                header: *active.user_header(),
                payload: active.payload(),
            };
            let outcome = handle(&request);
            let h = request.header.header;
            let receipt = UploadReceipt {
                header: MessageHeader::new(h.robot_id, h.episode, h.step, self.sequence),
                episode_id: request.header.episode_id,
                outcome: outcome as u32,
                reserved: 0,
            };
            self.sequence += 1;
            // A robot that vanished cannot be answered; it resends when back.
            if let Err(e) = active.send_copy(receipt) {
                tracing::warn!(
                    "cannot answer robot {} about episode {:032x}: {e:?}",
                    h.robot_id,
                    join_episode_id(request.header.episode_id)
                );
            }
            answered += 1;
        }
        Ok(answered)
    }
}
