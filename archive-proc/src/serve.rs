//! `archive-proc serve`: the archive's process. It answers the robots'
//! episode uploads over iceoryx2 request-response, each only after the
//! episode is durably committed ([`Archive::store`] returns after the
//! commit), so an answered episode is never lost and an unanswered one is
//! still on the robot, which resends it.
//!
//! [`handle_upload`] is the decision for one request, testable without IPC;
//! [`serve`] is the loop around it.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};
use dynamics::{EpisodeId, RepertoireId};
use ipc_ports::Ports;
use ipc_ports::upload::UploadServer;
use ipc_types::{EpisodeUploadHeader, ServiceNames, UploadOutcome, join_episode_id};

use crate::{Archive, ArchiveError, StoreOutcome};

/// Longest sleep between checks for a stop request.
const WAKE_TIMEOUT: Duration = Duration::from_millis(100);

/// What one upload request led to: the outcome the robot is told, and why
/// (for the log).
#[derive(Debug, PartialEq)]
pub struct Handled {
    /// The answer.
    pub outcome: UploadOutcome,
    /// The episode, if the request named one.
    pub id: EpisodeId,
    /// Why it was refused or deferred; empty when stored.
    pub reason: String,
}

/// Decides one upload of the local service: checks the header's length,
/// then [`handle_episode`].
pub fn handle_upload(
    archive: &mut Archive,
    header: &EpisodeUploadHeader,
    payload: &[u8],
) -> Handled {
    let id = EpisodeId(join_episode_id(header.episode_id));
    if header.payload_len as usize != payload.len() {
        return Handled {
            outcome: UploadOutcome::Rejected,
            id,
            reason: format!(
                "the header announces {} bytes, the request holds {}",
                header.payload_len,
                payload.len()
            ),
        };
    }
    handle_episode(archive, id, header.header.robot_id, payload)
}

/// Decides one upload of episode `id` from `robot`, whatever the transport:
/// decodes the episode (postcard), checks that it is the one named
/// ([`archive_link::decode_upload`]), and stores it. Malformed requests,
/// invalid episodes, another repertoire's episodes and a different episode
/// under a stored id are [`UploadOutcome::Rejected`] (the robot must not
/// retry); a fault of the store itself (disk, lock) is
/// [`UploadOutcome::RetryLater`].
pub fn handle_episode(archive: &mut Archive, id: EpisodeId, robot: u32, payload: &[u8]) -> Handled {
    let refuse = |reason: String| Handled {
        outcome: UploadOutcome::Rejected,
        id,
        reason,
    };
    let episode = match archive_link::decode_upload(id, robot, payload) {
        Ok(episode) => episode,
        Err(reason) => return refuse(reason),
    };
    match archive.store(&episode) {
        Ok(StoreOutcome::Stored) => Handled {
            outcome: UploadOutcome::Stored,
            id,
            reason: String::new(),
        },
        Ok(StoreOutcome::AlreadyStored) => Handled {
            outcome: UploadOutcome::AlreadyStored,
            id,
            reason: String::new(),
        },
        Err(
            e @ (ArchiveError::InvalidEpisode { .. }
            | ArchiveError::WrongRepertoire { .. }
            | ArchiveError::Conflict { .. }),
        ) => refuse(e.to_string()),
        Err(e) => Handled {
            outcome: UploadOutcome::RetryLater,
            id,
            reason: e.to_string(),
        },
    }
}

/// What `archive-proc serve` is asked to do.
#[derive(Clone, Debug)]
pub struct ServeConfig {
    /// The archive file (created if missing).
    pub db: PathBuf,
    /// Bind the archive to this repertoire and gait count before serving.
    pub repertoire: Option<(RepertoireId, u32)>,
    /// The namespace to serve (its robot id is unused: the service is the
    /// fleet's).
    pub names: ServiceNames,
    /// Re-cluster while serving and publish each new adaptation system
    /// ([`crate::recluster`]); `None` serves uploads only.
    pub recluster: Option<crate::recluster::ReclusterConfig>,
    /// Also serve robots on other hosts over zenoh ([`crate::net`]).
    pub net: Option<crate::net::NetConfig>,
}

/// Counts of a serve run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ServeSummary {
    /// Episodes newly stored.
    pub stored: u64,
    /// Retried uploads of stored episodes.
    pub already_stored: u64,
    /// Refused uploads.
    pub rejected: u64,
    /// Uploads deferred by a store fault.
    pub deferred: u64,
}

/// Publishes one adaptation system (its artifact bytes) over iceoryx2.
pub fn publish_system(
    publisher: &ipc_ports::SystemPublisher,
    system: &dynamics::AdaptationSystem,
    bytes: &[u8],
    sequence: u64,
) -> Result<()> {
    ipc_ports::Ports::publish_system(
        publisher,
        system.version,
        u32::try_from(system.clusters.len()).unwrap_or(u32::MAX),
        bytes,
        sequence,
    )
    .context("publishing an adaptation system")
}

/// Serves uploads until SIGTERM or SIGINT.
pub fn serve(config: &ServeConfig) -> Result<ServeSummary> {
    let mut archive = Archive::open(&config.db)?;
    if let Some((id, gaits)) = config.repertoire {
        archive.bind_repertoire(id, gaits)?;
    }
    let ports = Ports::new(config.names.clone())?;
    let mut server = UploadServer::new(&ports)?;
    // The worker opens its own connection, after this one has created and
    // migrated the file.
    let worker = match &config.recluster {
        Some(r) => Some((
            crate::recluster::spawn(config.db.clone(), r.clone())?,
            ports.system_publisher()?,
        )),
        None => None,
    };
    let mut system_sequence = 0u64;
    tracing::info!(
        db = %config.db.display(),
        namespace = config.names.namespace(),
        episodes = archive.count()?,
        "serving episode uploads"
    );
    let mut summary = ServeSummary::default();
    let net = match &config.net {
        Some(net) => Some(crate::net::NetArchive::start(&config.db, net)?),
        None => None,
    };
    let stored = |summary: &mut ServeSummary, handled: &Handled, robot: u32, attempt: u32| {
        match handled.outcome {
            UploadOutcome::Stored => {
                summary.stored += 1;
                if let Some((worker, _)) = &worker {
                    worker.episode_stored();
                }
                tracing::info!(id = %handled.id, robot, attempt, "episode stored");
            }
            UploadOutcome::AlreadyStored => {
                summary.already_stored += 1;
                tracing::info!(id = %handled.id, robot, attempt, "episode already stored");
            }
            UploadOutcome::Rejected => {
                summary.rejected += 1;
                tracing::warn!(id = %handled.id, robot, reason = handled.reason, "upload rejected");
            }
            UploadOutcome::RetryLater => {
                summary.deferred += 1;
                tracing::error!(id = %handled.id, robot, reason = handled.reason, "upload deferred: the store failed");
            }
        }
    };
    while !ports.stop_requested() {
        server.wait(WAKE_TIMEOUT)?;
        server
            .serve_pending(|request| {
                let handled = handle_upload(&mut archive, &request.header, request.payload);
                stored(
                    &mut summary,
                    &handled,
                    request.header.header.robot_id,
                    request.header.attempt,
                );
                handled.outcome
            })
            .context("serving uploads")?;
        if let Some(net) = &net {
            for event in net.events() {
                // The network carries no attempt count: 0.
                stored(&mut summary, &event.handled, event.robot, 0);
                if event.reply_dropped {
                    tracing::warn!(id = %event.handled.id, robot = event.robot, "reply dropped after the commit (fault injection)");
                }
            }
            if !net.is_serving() {
                anyhow::bail!("the network upload service stopped (see the log above)");
            }
        }
        if let Some((worker, publisher)) = &worker {
            for (system, bytes) in worker.new_systems() {
                publish_system(publisher, &system, &bytes, system_sequence)?;
                system_sequence += 1;
                if let Some(net) = &net {
                    let message = archive_link::SystemMessage {
                        version: system.version,
                        clusters: u32::try_from(system.clusters.len()).unwrap_or(u32::MAX),
                        bytes,
                    };
                    // A publication the network refused is logged: the
                    // latest-system queryable still serves it.
                    if let Err(e) = net.publish(&message) {
                        tracing::error!(version = system.version, error = %e, "cannot publish a system over zenoh");
                    }
                }
                tracing::info!(
                    version = system.version,
                    clusters = system.clusters.len(),
                    "adaptation system published"
                );
            }
        }
    }
    tracing::info!(?summary, "stopping");
    Ok(summary)
}
