//! What crosses the network, postcard-encoded: an upload's payload is the
//! episode itself (the same bytes as the local upload service's), its reply
//! an [`UploadReply`]; a published or queried system is a
//! [`SystemMessage`] around the system's artifact bytes (the same bytes the
//! archive publishes over iceoryx2, so a learner reads either).

use dynamics::{Episode, EpisodeId};
use ipc_types::UploadOutcome;
use serde::{Deserialize, Serialize};

use crate::LinkError;

/// The archive's answer to one upload.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct UploadReply {
    /// An [`UploadOutcome`] as its wire value.
    pub outcome: u32,
    /// Why it was refused or deferred; empty when stored.
    pub reason: String,
}

impl UploadReply {
    /// The reply `outcome`, with its reason.
    pub fn new(outcome: UploadOutcome, reason: impl Into<String>) -> Self {
        Self {
            outcome: outcome as u32,
            reason: reason.into(),
        }
    }

    /// The outcome, if the wire value is one.
    pub fn outcome(&self) -> Option<UploadOutcome> {
        UploadOutcome::from_wire(self.outcome)
    }

    /// The reply's bytes.
    pub fn encode(&self) -> Vec<u8> {
        // A struct of an integer and a string always encodes.
        postcard::to_allocvec(self).unwrap_or_default()
    }

    /// A reply from its bytes.
    pub fn decode(bytes: &[u8]) -> Result<Self, LinkError> {
        match postcard::take_from_bytes::<Self>(bytes) {
            Ok((reply, [])) if reply.outcome().is_some() => Ok(reply),
            Ok((reply, [])) => Err(LinkError::Malformed(format!(
                "an upload reply with outcome {}, which is none",
                reply.outcome
            ))),
            Ok((_, rest)) => Err(LinkError::Malformed(format!(
                "{} bytes after an upload reply",
                rest.len()
            ))),
            Err(e) => Err(LinkError::Malformed(format!("not an upload reply: {e}"))),
        }
    }
}

/// An adaptation system on the network.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SystemMessage {
    /// The system's version.
    pub version: u64,
    /// Its clusters.
    pub clusters: u32,
    /// Its artifact bytes (`dynamics::artifact`'s format: magic, version,
    /// CRC), which the learner checks and decodes.
    pub bytes: Vec<u8>,
}

impl SystemMessage {
    /// The message's bytes.
    pub fn encode(&self) -> Vec<u8> {
        postcard::to_allocvec(self).unwrap_or_default()
    }

    /// A message from its bytes.
    pub fn decode(bytes: &[u8]) -> Result<Self, LinkError> {
        match postcard::take_from_bytes::<Self>(bytes) {
            Ok((message, [])) => Ok(message),
            Ok((_, rest)) => Err(LinkError::Malformed(format!(
                "{} bytes after an adaptation system",
                rest.len()
            ))),
            Err(e) => Err(LinkError::Malformed(format!(
                "not an adaptation-system message: {e}"
            ))),
        }
    }
}

/// The episode an upload carries, checked against what its request names:
/// episode `id`, sent by `robot`. The one rule for both transports (the
/// local upload service and the network's); the reason is the refusal's.
pub fn decode_upload(id: EpisodeId, robot: u32, payload: &[u8]) -> Result<Episode, String> {
    let episode = match postcard::take_from_bytes::<Episode>(payload) {
        Ok((episode, [])) => episode,
        Ok((_, rest)) => return Err(format!("{} bytes after the episode", rest.len())),
        Err(e) => return Err(format!("not an encoded episode: {e}")),
    };
    if episode.id != id {
        return Err(format!(
            "the request names episode {id}, the payload is {}",
            episode.id
        ));
    }
    if episode.robot != robot {
        return Err(format!(
            "sent by robot {robot}, the episode is robot {}'s",
            episode.robot
        ));
    }
    Ok(episode)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamics::{ArcParams, EpisodeInteraction, RepertoireId};

    fn episode() -> Episode {
        Episode {
            id: EpisodeId::new(4, 1, 9),
            robot: 4,
            repertoire: RepertoireId(11),
            recorded_at_ms: 5,
            interactions: vec![EpisodeInteraction {
                gait: 2,
                displacement: [0.3, 0.1],
                yaw_change: 0.1,
                arc: ArcParams::new(0.1, 0.02, 0.0),
                collided: false,
            }],
        }
    }

    #[test]
    fn an_upload_is_the_episode_it_names_from_the_robot_that_sends_it() {
        let e = episode();
        let bytes = postcard::to_allocvec(&e).unwrap();
        assert_eq!(decode_upload(e.id, 4, &bytes), Ok(e.clone()));
        assert!(
            decode_upload(EpisodeId::new(4, 1, 8), 4, &bytes)
                .unwrap_err()
                .contains("names")
        );
        assert!(
            decode_upload(e.id, 5, &bytes)
                .unwrap_err()
                .contains("robot 4's")
        );
        assert!(decode_upload(e.id, 4, &bytes[..bytes.len() - 3]).is_err());
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(
            decode_upload(e.id, 4, &longer)
                .unwrap_err()
                .contains("after")
        );
    }

    #[test]
    fn replies_and_systems_round_trip_and_garbage_is_an_error() {
        let reply = UploadReply::new(UploadOutcome::AlreadyStored, "");
        assert_eq!(UploadReply::decode(&reply.encode()).unwrap(), reply);
        assert!(UploadReply::decode(&[99, 0]).is_err());
        assert!(UploadReply::decode(&[]).is_err());
        let system = SystemMessage {
            version: 3,
            clusters: 2,
            bytes: vec![1, 2, 3],
        };
        assert_eq!(SystemMessage::decode(&system.encode()).unwrap(), system);
        let mut bytes = system.encode();
        bytes.push(7);
        assert!(SystemMessage::decode(&bytes).is_err());
    }
}
