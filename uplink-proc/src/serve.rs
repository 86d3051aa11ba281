//! The uplink's pump: on the robot's host, it offers the robot's processes
//! the archive's two iceoryx2 services (episode upload, adaptation
//! systems), so the simulator and the learner do not know whether their
//! archive is local or across a network.
//!
//! An upload is answered "stored" once the episode is in the uplink's spool
//! (synced to disk): from then on the uplink owes it to the archive, and
//! forwards it ([`crate::link`]) until the archive holds it. A system from
//! the archive is republished if it is newer than the last one.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use dynamics::EpisodeId;
use ipc_ports::Ports;
use ipc_ports::upload::UploadServer;
use ipc_types::{ServiceNames, UploadOutcome, join_episode_id};
use spool::Spool;

use crate::link::{FromLink, LinkConfig, ToLink};

/// Longest sleep of the pump between looks at the link's messages: the
/// bound on how late a received system reaches the robot's learner.
const WAKE: Duration = Duration::from_millis(5);

/// How long the uplink waits for its first connection before it warns
/// (zenoh retries quietly: a wrong certificate or address looks like an
/// archive that is not up yet).
const CONNECT_WARNING: Duration = Duration::from_secs(10);

/// How long a stopping uplink waits for its link thread.
const STOP_WAIT: Duration = Duration::from_secs(2);

/// What `uplink-proc serve` is asked to do.
#[derive(Clone, Debug)]
pub struct UplinkConfig {
    /// The robot's namespace (its processes' services).
    pub names: ServiceNames,
    /// The spool (created if missing).
    pub spool: PathBuf,
    /// The archive across the network.
    pub link: LinkConfig,
}

/// Counts of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct UplinkSummary {
    /// Local uploads spooled and answered.
    pub spooled: u64,
    /// Local uploads refused.
    pub refused_locally: u64,
    /// Episodes the archive now holds.
    pub forwarded: u64,
    /// Episodes the archive refused.
    pub refused_by_archive: u64,
    /// Systems republished.
    pub systems: u64,
}

/// Decides one local upload: the episode must decode, be the one named and
/// be this uplink's robot's; then it is spooled and the answer is
/// [`UploadOutcome::Stored`], or [`UploadOutcome::RetryLater`] if the spool
/// cannot take it (the robot keeps its copy and resends).
pub fn accept(
    spool: &Spool,
    robot: u32,
    id: EpisodeId,
    sender: u32,
    payload: &[u8],
) -> (UploadOutcome, String) {
    if sender != robot {
        return (
            UploadOutcome::Rejected,
            format!("this uplink carries robot {robot}'s episodes, not robot {sender}'s"),
        );
    }
    let episode = match archive_link::decode_upload(id, sender, payload) {
        Ok(episode) => episode,
        Err(reason) => return (UploadOutcome::Rejected, reason),
    };
    match spool.keep(&episode) {
        Ok(_) => (UploadOutcome::Stored, String::new()),
        Err(e) => (UploadOutcome::RetryLater, format!("{e:#}")),
    }
}

/// Runs the uplink until SIGTERM or SIGINT.
pub fn serve(config: &UplinkConfig) -> Result<UplinkSummary> {
    let robot = config.link.robot;
    let spool = Spool::open(&config.spool)?;
    let ports = Ports::new(config.names.clone())?;
    let mut server = UploadServer::new(&ports)?;
    let publisher = ports.system_publisher()?;
    let (to_link, link_inbox) = crossbeam::channel::unbounded();
    let (link_outbox, from_link) = crossbeam::channel::unbounded();
    let link = crate::link::spawn(config.link.clone(), spool.clone(), link_inbox, link_outbox)?;

    // What an earlier uplink left, first.
    let (waiting, corrupt) = spool.waiting()?;
    for path in &corrupt {
        tracing::error!(file = %path.display(), "a spool file that does not decode is set aside");
    }
    tracing::info!(
        robot,
        namespace = config.names.namespace(),
        spool = %config.spool.display(),
        waiting = waiting.len(),
        archive = config.link.endpoint,
        "uplink serving"
    );
    for episode in waiting {
        let bytes = postcard::to_allocvec(&episode).context("encoding a spooled episode")?;
        let _ = to_link.send(ToLink::Forward(episode.id, bytes));
    }

    let mut summary = UplinkSummary::default();
    let mut newest: Option<u64> = None;
    let mut sequence = 0u64;
    let started = Instant::now();
    let mut connected = false;
    let mut warned = false;
    while !ports.stop_requested() {
        server.wait(WAKE)?;
        server
            .serve_pending(|request| {
                let id = EpisodeId(join_episode_id(request.header.episode_id));
                let sender = request.header.header.robot_id;
                let (outcome, reason) = if request.header.payload_len as usize == request.payload.len() {
                    accept(&spool, robot, id, sender, request.payload)
                } else {
                    (UploadOutcome::Rejected, "the header's length is not the payload's".into())
                };
                match outcome {
                    UploadOutcome::Stored => {
                        summary.spooled += 1;
                        let _ = to_link.send(ToLink::Forward(id, request.payload.to_vec()));
                        tracing::info!(%id, "episode spooled");
                    }
                    UploadOutcome::Rejected => {
                        summary.refused_locally += 1;
                        tracing::warn!(%id, sender, reason, "upload refused");
                    }
                    _ => tracing::error!(%id, reason, "cannot spool an episode; the robot resends it"),
                }
                outcome
            })
            .context("serving uploads")?;
        for message in from_link.try_iter() {
            match message {
                FromLink::System(system) => {
                    if newest.is_some_and(|v| system.version <= v) {
                        continue;
                    }
                    ipc_ports::Ports::publish_system(
                        &publisher,
                        system.version,
                        system.clusters,
                        &system.bytes,
                        sequence,
                    )
                    .context("republishing an adaptation system")?;
                    sequence += 1;
                    newest = Some(system.version);
                    summary.systems += 1;
                    tracing::info!(
                        version = system.version,
                        clusters = system.clusters,
                        "adaptation system republished"
                    );
                }
                FromLink::Archive(up) => tracing::info!(up, "archive liveliness"),
                FromLink::Connected => connected = true,
                FromLink::Settled { refused: None, .. } => summary.forwarded += 1,
                FromLink::Settled {
                    refused: Some(_), ..
                } => summary.refused_by_archive += 1,
            }
        }
        if !connected && !warned && started.elapsed() >= CONNECT_WARNING {
            warned = true;
            tracing::warn!(
                archive = config.link.endpoint,
                seconds = CONNECT_WARNING.as_secs(),
                "not connected to the archive yet (still trying): is it up at this endpoint, and are \
                 these the fleet's certificates? Episodes wait in the spool meanwhile"
            );
        }
        if link.is_finished() {
            return match link.join() {
                Ok(Ok(())) => Err(anyhow::anyhow!("the link thread ended")),
                Ok(Err(e)) => Err(e.context("the link to the archive failed")),
                Err(_) => Err(anyhow::anyhow!("the link thread panicked")),
            };
        }
    }
    let _ = to_link.send(ToLink::Stop);
    // The spool holds what is unanswered; a link stuck connecting to an
    // archive that is not there is not waited for.
    let deadline = Instant::now() + STOP_WAIT;
    while !link.is_finished() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(10));
    }
    tracing::info!(?summary, "stopping");
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamics::{ArcParams, Episode, EpisodeInteraction, RepertoireId};

    #[test]
    fn a_local_upload_is_spooled_before_it_is_answered_and_only_this_robots() {
        let dir =
            std::env::temp_dir().join(format!("colearn-uplink-accept-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let spool = Spool::open(&dir).unwrap();
        let episode = Episode {
            id: EpisodeId::new(9, 1, 1),
            robot: 9,
            repertoire: RepertoireId(3),
            recorded_at_ms: 1,
            interactions: vec![EpisodeInteraction {
                gait: 0,
                displacement: [0.1, 0.0],
                yaw_change: 0.0,
                arc: ArcParams::new(0.1, 0.0, 0.0),
                collided: false,
            }],
        };
        let bytes = postcard::to_allocvec(&episode).unwrap();
        assert_eq!(
            accept(&spool, 9, episode.id, 9, &bytes).0,
            UploadOutcome::Stored
        );
        assert_eq!(spool.waiting().unwrap().0, vec![episode.clone()]);
        let (outcome, reason) = accept(&spool, 8, episode.id, 9, &bytes);
        assert_eq!(outcome, UploadOutcome::Rejected);
        assert!(reason.contains("robot 8's"), "{reason}");
        assert_eq!(
            accept(&spool, 9, episode.id, 9, &bytes[..4]).0,
            UploadOutcome::Rejected
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
