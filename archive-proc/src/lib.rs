//! The archive of colearn (its design: `docs/architecture.md`): the durable
//! store of the episodes robots upload (Sec. IV-D of the paper,
//! "Collaborative Learning with Dirichlet Process Clustering for Rapid Online
//! Adaptation in Robotics"), and the clustering of those episodes.
//!
//! - [`store`]: [`Archive`], an SQLite file (WAL, durable commits) holding
//!   [`dynamics::Episode`]s keyed by their [`dynamics::EpisodeId`]. Storing
//!   is idempotent by id and committed before it returns, so the upload
//!   handler can answer the robot right after [`Archive::store`].
//! - [`serve`]: `archive-proc serve`, the upload service over iceoryx2
//!   request-response ([`serve::handle_episode`] decides one upload, from
//!   either transport), and [`net`] its side on the network (zenoh), for
//!   robots on other hosts.
//! - [`schema`]: the tables, the `schema_version` table and the migrations.
//! - [`export`]: the CSV export; [`inspect`]: integrity checks and counts.
//! - [`error`]: [`ArchiveError`], every variant naming the file.
//!
//! The store knows nothing of Gaussian processes, of the simulator or of IPC:
//! it takes and gives plain [`dynamics::Episode`]s; only [`serve`] and
//! [`net`] know the transports. [`cluster`] clusters [`Archive::episodes`] by dynamics with the
//! `dpmm` sampler into an adaptation system (a serving archive keeps a
//! [`cluster::ClusterView`] between clusterings, and its likelihood rows in
//! [`likelihood_rows`]); [`cluster_report`] judges it against the labels of
//! generated data and draws Fig. 13; [`cluster_bench`] measures the
//! clustering at a fleet's scale.
//!
//! ```
//! use archive_proc::{Archive, StoreOutcome};
//! use dynamics::{ArcParams, Episode, EpisodeId, EpisodeInteraction, RepertoireId};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let path = std::env::temp_dir().join(format!("archive-doctest-{}.db", std::process::id()));
//! # let _ = std::fs::remove_file(&path);
//! let mut archive = Archive::open(&path)?;
//! let episode = Episode {
//!     id: EpisodeId::new(3, 0, 1),
//!     robot: 3,
//!     repertoire: RepertoireId(42),
//!     recorded_at_ms: 1_700_000_000_000,
//!     interactions: vec![EpisodeInteraction {
//!         gait: 17,
//!         displacement: [0.8, 0.1],
//!         yaw_change: 0.05,
//!         arc: ArcParams::new(0.2, 0.0125, 0.1),
//!         collided: false,
//!     }],
//! };
//! assert_eq!(archive.store(&episode)?, StoreOutcome::Stored);
//! // A retried upload is answered without storing twice.
//! assert_eq!(archive.store(&episode)?, StoreOutcome::AlreadyStored);
//! assert_eq!(archive.get(episode.id)?, Some(episode));
//! # drop(archive);
//! # for suffix in ["", "-wal", "-shm"] {
//! #     let _ = std::fs::remove_file(format!("{}{suffix}", path.display()));
//! # }
//! # Ok(())
//! # }
//! ```

pub mod cli;
pub mod cluster;
pub mod cluster_bench;
pub mod cluster_report;
pub mod cluster_view;
pub mod error;
pub mod export;
pub mod inspect;
pub mod likelihood_rows;
pub mod net;
pub mod recluster;
mod rows;
pub mod schema;
pub mod serve;
pub mod store;
pub mod synthetic;

pub use error::ArchiveError;
pub use export::CSV_HEADER;
pub use inspect::ArchiveStats;
pub use schema::SCHEMA_VERSION;
pub use store::{
    Archive, ArchiveOptions, BUSY_TIMEOUT, Durability, RepertoireBinding, StoreOutcome,
};
