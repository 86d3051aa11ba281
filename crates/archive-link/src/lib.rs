//! The link between robots and an archive on another host, over zenoh
//! (issue 28; `docs/architecture.md`, "Across hosts"): what both ends must
//! agree on and nothing else.
//!
//! - [`keys`]: the key expressions of a fleet ([`FleetKeys`]), with the
//!   robot's name in its upload key so that an access rule can bind it to
//!   the robot's certificate.
//! - [`wire`]: the messages ([`UploadReply`], [`SystemMessage`]) and the one
//!   rule of what an upload must be ([`decode_upload`]), shared with the
//!   archive's local upload service.
//! - [`config`]: the archive's (router) and an uplink's (client) sessions,
//!   every timeout, scouting and security setting explicit; the access
//!   rules.
//! - [`certs`]: a fleet's private CA and certificates (`colearn certs`).
//!
//! It knows zenoh, episodes and the upload outcomes; it must not know the
//! archive's store, iceoryx2 or what the robots do.

pub mod certs;
pub mod config;
pub mod keys;
pub mod wire;

use std::path::PathBuf;

pub use certs::{DEFAULT_FLEET, FleetCerts, FleetManifest, Resolved, Side, resolve};
pub use config::{Security, TlsIdentity, access_rules, archive_config, uplink_config};
pub use keys::{FleetKeys, parse_robot_name, robot_name};
pub use wire::{SystemMessage, UploadReply, decode_upload};

/// The zenoh session type.
pub use zenoh::Session;

/// What can go wrong on the link.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// A fleet name that cannot be a key segment.
    #[error(
        "fleet name {0:?}: use 1 to 64 ASCII letters, digits, '-' or '_' (it is a key segment)"
    )]
    FleetName(String),
    /// A session setting zenoh refused, or an endpoint that does not fit.
    #[error("zenoh configuration: {0}")]
    Config(String),
    /// A certificate that cannot be made or found.
    #[error("certificates: {0}")]
    Certificate(String),
    /// A file that cannot be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A message that does not decode.
    #[error("malformed message: {0}")]
    Malformed(String),
    /// Zenoh itself failed (opening a session, declaring, sending).
    #[error("zenoh: {0}")]
    Zenoh(String),
}

impl LinkError {
    /// A zenoh error, with what was being done.
    pub fn zenoh(what: &str) -> impl FnOnce(zenoh::Error) -> Self + '_ {
        move |e| Self::Zenoh(format!("{what}: {e}"))
    }
}

/// Opens a session with `config` (blocking).
pub fn open(config: zenoh::Config) -> Result<Session, LinkError> {
    use zenoh::Wait as _;
    zenoh::open(config)
        .wait()
        .map_err(LinkError::zenoh("opening the session"))
}
