//! The durable episode store: [`Archive`].
//!
//! One SQLite file in WAL mode. [`Archive::store`] validates an episode and
//! writes it in one `BEGIN IMMEDIATE` transaction that has committed (and,
//! with [`Durability::Full`], reached the disk) when it returns: the upload
//! handler answers the robot only after it, so an answered episode is never
//! lost, and a robot that retries an unanswered one gets
//! [`StoreOutcome::AlreadyStored`] if the first attempt did commit.
//!
//! Concurrency: one writer process (`archive-proc serve`) owns an archive.
//! Readers in other processes (`archive-proc export`, `stats`) may open it at
//! the same time: WAL lets them read a consistent snapshot while the writer
//! commits. A second writer would not corrupt anything (every store is one
//! immediate transaction that re-checks the id inside it, and SQLite
//! serialises writers, waiting up to [`BUSY_TIMEOUT`]), but it is not a
//! supported set-up. An [`Archive`] is one connection: use it from one thread
//! at a time (`store` takes `&mut self`).

use crate::error::ArchiveError;
use crate::rows::{
    EpisodeHead, describe_difference, insert_episode, load_episode, nonnegative, read_binding,
    read_header, read_interaction,
};
use crate::schema;
use dynamics::{EnvironmentLabel, Episode, EpisodeId, EpisodeInteraction, RepertoireId};
use rusqlite::{Connection, OpenFlags, OptionalExtension, TransactionBehavior, params};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How long a statement waits for another connection's lock before failing
/// with "database is locked".
pub const BUSY_TIMEOUT: Duration = Duration::from_secs(5);

/// How hard a commit insists on reaching the disk (`PRAGMA synchronous`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Durability {
    /// `synchronous = FULL`: every commit fsyncs the WAL before it returns,
    /// so an episode the robot was told is stored survives a power cut or an
    /// OS crash as well as a crash of the process. The default: the upload
    /// protocol promises exactly this, and at one episode per robot every
    /// few tens of seconds an fsync per commit costs nothing that matters.
    #[default]
    Full,
    /// `synchronous = NORMAL`: commits reach the OS but are fsynced only at
    /// checkpoints. Survives a crash of the process (the tests' crash test
    /// holds), not a power cut: the last commits may roll back. For bulk
    /// imports and benchmarks.
    Normal,
}

impl Durability {
    fn pragma(self) -> &'static str {
        match self {
            Self::Full => "FULL",
            Self::Normal => "NORMAL",
        }
    }
}

/// How to open an archive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ArchiveOptions {
    /// Create the file (and the schema) if it does not exist. When false, a
    /// missing file is [`ArchiveError::Missing`] and an empty one
    /// [`ArchiveError::NotAnArchive`].
    pub create: bool,
    /// Commit durability.
    pub durability: Durability,
    /// Run SQLite's `PRAGMA quick_check` when opening, so a damaged file is
    /// reported at once rather than at the first read of a damaged page.
    /// Linear in the file's size.
    pub verify_on_open: bool,
}

impl Default for ArchiveOptions {
    fn default() -> Self {
        Self {
            create: true,
            durability: Durability::Full,
            verify_on_open: true,
        }
    }
}

/// What [`Archive::store`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StoreOutcome {
    /// The episode is new and is now stored.
    Stored,
    /// The same episode was already stored (a retried upload); nothing changed.
    AlreadyStored,
}

/// The repertoire an archive holds episodes of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RepertoireBinding {
    /// The repertoire.
    pub id: RepertoireId,
    /// Its gait count, once known ([`Archive::bind_repertoire`]); without it
    /// gait indices are not range-checked.
    pub gaits: Option<u32>,
}

/// An open episode archive. See the [module documentation](self).
#[derive(Debug)]
pub struct Archive {
    pub(crate) conn: Connection,
    pub(crate) path: PathBuf,
    schema_version_found: i64,
}

impl Archive {
    /// Opens the archive at `path`, creating it if needed, with durable
    /// commits ([`ArchiveOptions::default`]).
    pub fn open(path: impl AsRef<Path>) -> Result<Self, ArchiveError> {
        Self::open_with(path, ArchiveOptions::default())
    }

    /// Opens an archive that must already exist (for readers: export, stats).
    pub fn open_existing(path: impl AsRef<Path>) -> Result<Self, ArchiveError> {
        Self::open_with(
            path,
            ArchiveOptions {
                create: false,
                ..ArchiveOptions::default()
            },
        )
    }

    /// Opens the archive at `path` with `options`: sets WAL mode, the
    /// durability, foreign keys and the busy timeout, checks the file is a
    /// colearn archive, migrates its schema and, if asked, checks its pages.
    pub fn open_with(
        path: impl AsRef<Path>,
        options: ArchiveOptions,
    ) -> Result<Self, ArchiveError> {
        let path = path.as_ref().to_path_buf();
        if !options.create && !path.exists() {
            return Err(ArchiveError::Missing { path });
        }
        let mut flags = OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_NO_MUTEX;
        if options.create {
            flags |= OpenFlags::SQLITE_OPEN_CREATE;
        }
        let mut conn =
            Connection::open_with_flags(&path, flags).map_err(|source| ArchiveError::Open {
                path: path.clone(),
                source,
            })?;
        // Connection settings: they write nothing to the file.
        conn.busy_timeout(BUSY_TIMEOUT)
            .and_then(|()| conn.pragma_update(None, "synchronous", options.durability.pragma()))
            .and_then(|()| conn.pragma_update(None, "foreign_keys", "ON"))
            .map_err(ArchiveError::at(&path, "setting the connection up"))?;
        // Is it an archive at all? (Reads the header: garbage or another
        // application's database fails here, before anything is written.) A
        // new file gets its schema here, in one transaction (rollback journal:
        // WAL is switched on just after, and persists in the file).
        let found = schema::migrate(&mut conn, &path, options.create)?;
        let mode: String = conn
            .query_row("PRAGMA journal_mode = WAL", [], |r| r.get(0))
            .map_err(ArchiveError::at(&path, "setting WAL mode"))?;
        if !mode.eq_ignore_ascii_case("wal") {
            return Err(ArchiveError::Setup {
                path,
                detail: format!("WAL mode refused (journal mode is {mode})"),
            });
        }
        let archive = Self {
            conn,
            path,
            schema_version_found: found,
        };
        if options.verify_on_open {
            archive.quick_check()?;
        }
        tracing::debug!(path = %archive.path.display(), schema_found = found, "archive open");
        Ok(archive)
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The schema version the file had when opened (0: created now).
    pub fn schema_version_found(&self) -> i64 {
        self.schema_version_found
    }

    pub(crate) fn err(
        &self,
        operation: &'static str,
    ) -> impl FnOnce(rusqlite::Error) -> ArchiveError + '_ {
        ArchiveError::at(&self.path, operation)
    }

    /// The repertoire the archive holds, if fixed yet.
    pub fn repertoire(&self) -> Result<Option<RepertoireBinding>, ArchiveError> {
        read_binding(&self.conn, &self.path)
    }

    /// Binds the archive to `repertoire` of `gaits` gaits: from now on it
    /// refuses episodes of any other repertoire or with a gait index >=
    /// `gaits`. Binding again to the same values is a no-op; binding an
    /// archive that holds another repertoire, or another gait count, or
    /// episodes using gaits >= `gaits`, is [`ArchiveError::Binding`].
    ///
    /// Without a binding, the first stored episode fixes the repertoire (not
    /// the gait count).
    pub fn bind_repertoire(
        &mut self,
        repertoire: RepertoireId,
        gaits: u32,
    ) -> Result<(), ArchiveError> {
        let path = self.path.clone();
        let refuse = |reason: String| ArchiveError::Binding {
            path: path.clone(),
            requested: repertoire,
            reason,
        };
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(ArchiveError::at(&path, "starting a transaction"))?;
        match read_binding(&tx, &path)? {
            Some(b) if b.id != repertoire => {
                return Err(refuse(format!("it holds repertoire {}", b.id)));
            }
            Some(RepertoireBinding {
                gaits: Some(known), ..
            }) if known != gaits => {
                return Err(refuse(format!("it is bound to {known} gaits, not {gaits}")));
            }
            Some(RepertoireBinding { gaits: Some(_), .. }) => return Ok(()),
            _ => {}
        }
        let highest: Option<i64> = tx
            .query_row("SELECT max(gait) FROM interactions", [], |r| r.get(0))
            .map_err(ArchiveError::at(&path, "reading gait indices"))?;
        if let Some(highest) = highest.filter(|&g| g >= i64::from(gaits)) {
            return Err(refuse(format!(
                "stored episodes use gait {highest}, outside {gaits} gaits"
            )));
        }
        tx.execute(
            "INSERT INTO archive_meta (singleton, repertoire, gaits) VALUES (1, ?1, ?2)
             ON CONFLICT (singleton) DO UPDATE SET gaits = excluded.gaits",
            params![repertoire.0 as i64, gaits],
        )
        .map_err(ArchiveError::at(&path, "binding the repertoire"))?;
        tx.commit()
            .map_err(ArchiveError::at(&path, "committing the binding"))
    }

    /// Stores `episode`, durably, exactly once. See the
    /// [module documentation](self).
    ///
    /// Refuses (typed errors, nothing written): an invalid episode
    /// ([`Episode::validate`] against the bound gait count, if any), one of
    /// another repertoire, and one whose id is already stored with different
    /// content ([`ArchiveError::Conflict`]). The same episode again is
    /// [`StoreOutcome::AlreadyStored`].
    pub fn store(&mut self, episode: &Episode) -> Result<StoreOutcome, ArchiveError> {
        let path = &self.path;
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(ArchiveError::at(path, "starting the store transaction"))?;
        let binding = read_binding(&tx, path)?;
        if let Some(b) = binding
            && b.id != episode.repertoire
        {
            return Err(ArchiveError::WrongRepertoire {
                path: path.clone(),
                id: episode.id,
                expected: b.id,
                found: episode.repertoire,
            });
        }
        let gaits = binding
            .and_then(|b| b.gaits)
            .map_or(usize::MAX, |g| g as usize);
        episode
            .validate(gaits)
            .map_err(|source| ArchiveError::InvalidEpisode {
                path: path.clone(),
                id: episode.id,
                source,
            })?;
        if let Some(stored) = load_episode(&tx, path, episode.id)? {
            return if stored == *episode {
                Ok(StoreOutcome::AlreadyStored)
            } else {
                Err(ArchiveError::Conflict {
                    path: path.clone(),
                    id: episode.id,
                    detail: describe_difference(&stored, episode),
                })
            };
        }
        if binding.is_none() {
            tx.execute(
                "INSERT INTO archive_meta (singleton, repertoire, gaits) VALUES (1, ?1, NULL)",
                [episode.repertoire.0 as i64],
            )
            .map_err(ArchiveError::at(path, "recording the repertoire"))?;
        }
        insert_episode(&tx, path, episode)?;
        tx.commit()
            .map_err(ArchiveError::at(path, "committing the episode"))?;
        tracing::debug!(id = %episode.id, robot = episode.robot, "episode stored");
        Ok(StoreOutcome::Stored)
    }

    /// The episode stored under `id`, if any.
    pub fn get(&self, id: EpisodeId) -> Result<Option<Episode>, ArchiveError> {
        load_episode(&self.conn, &self.path, id)
    }

    /// Whether an episode is stored under `id`.
    pub fn contains(&self, id: EpisodeId) -> Result<bool, ArchiveError> {
        self.conn
            .query_row(
                "SELECT 1 FROM episodes WHERE id = ?1",
                [&id.to_be_bytes()[..]],
                |_| Ok(()),
            )
            .optional()
            .map(|o| o.is_some())
            .map_err(self.err("looking up an episode"))
    }

    /// Episodes stored.
    pub fn count(&self) -> Result<u64, ArchiveError> {
        self.conn
            .query_row("SELECT count(*) FROM episodes", [], |r| nonnegative(r, 0))
            .map_err(self.err("counting episodes"))
    }

    /// Interactions stored.
    pub fn interaction_count(&self) -> Result<u64, ArchiveError> {
        self.conn
            .query_row("SELECT count(*) FROM interactions", [], |r| {
                nonnegative(r, 0)
            })
            .map_err(self.err("counting interactions"))
    }

    /// Every episode, in upload order (all in memory: the clustering needs
    /// them all anyway).
    pub fn episodes(&self) -> Result<Vec<Episode>, ArchiveError> {
        Ok(self.episodes_after(0)?.0)
    }

    /// The episodes stored after upload number `seq` (0: all of them), in
    /// upload order, and the upload number of the last one (`seq` if there
    /// is none): what a reader that keeps the episodes it has read asks
    /// for next.
    pub fn episodes_after(&self, seq: i64) -> Result<(Vec<Episode>, i64), ArchiveError> {
        let mut out: Vec<Episode> = Vec::new();
        let mut last = seq;
        self.for_each_interaction_after(seq, |header, index, interaction| {
            if index == 0 {
                out.push(Episode {
                    id: header.id,
                    robot: header.robot,
                    repertoire: header.repertoire,
                    recorded_at_ms: header.recorded_at_ms,
                    interactions: Vec::with_capacity(header.interaction_count),
                });
                last = last.max(header.seq);
            }
            if let Some(e) = out.last_mut() {
                e.interactions.push(interaction);
            }
            Ok(())
        })?;
        Ok((out, last))
    }

    /// Records the true environment of stored episode `id` (generated
    /// data), replacing any earlier label: for evaluating a clustering only.
    pub fn set_label(
        &mut self,
        id: EpisodeId,
        name: &str,
        environment: &EnvironmentLabel,
    ) -> Result<(), ArchiveError> {
        if !self.contains(id)? {
            return Err(ArchiveError::bad_row(
                &self.path,
                format!("no episode {id} to label"),
            ));
        }
        self.conn
            .execute(
                "INSERT INTO episode_labels (episode, label, damaged_leg, friction, torque_scale)
                 VALUES (?1, ?2, ?3, ?4, ?5)
                 ON CONFLICT (episode) DO UPDATE SET label = excluded.label,
                     damaged_leg = excluded.damaged_leg, friction = excluded.friction,
                     torque_scale = excluded.torque_scale",
                params![
                    &id.to_be_bytes()[..],
                    name,
                    environment.damaged_leg,
                    environment.friction,
                    environment.torque_scale
                ],
            )
            .map(|_| ())
            .map_err(self.err("labelling an episode"))
    }

    /// Every episode's label, if it has one (evaluation only).
    pub fn labels(
        &self,
    ) -> Result<std::collections::HashMap<EpisodeId, (String, EnvironmentLabel)>, ArchiveError>
    {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT episode, label, damaged_leg, friction, torque_scale FROM episode_labels",
            )
            .map_err(self.err("reading labels"))?;
        let rows = stmt
            .query_map([], |r| {
                let key: Vec<u8> = r.get(0)?;
                Ok((
                    key,
                    r.get::<_, String>(1)?,
                    r.get::<_, Option<u8>>(2)?,
                    r.get::<_, f64>(3)?,
                    r.get::<_, f64>(4)?,
                ))
            })
            .map_err(self.err("reading labels"))?;
        let mut out = std::collections::HashMap::new();
        for row in rows {
            let (key, name, damaged_leg, friction, torque_scale) =
                row.map_err(self.err("reading labels"))?;
            let bytes: [u8; 16] = key.try_into().map_err(|_| {
                ArchiveError::bad_row(&self.path, "a label's episode id is not 16 bytes")
            })?;
            out.insert(
                EpisodeId(u128::from_be_bytes(bytes)),
                (
                    name,
                    EnvironmentLabel {
                        damaged_leg,
                        friction,
                        torque_scale,
                    },
                ),
            );
        }
        Ok(out)
    }

    /// Calls `f(episode header, index, interaction)` for every interaction,
    /// in upload order then index order, streaming (for exports). Checks
    /// each episode's interactions are numbered 0..interaction_count.
    pub(crate) fn for_each_interaction(
        &self,
        f: impl FnMut(&EpisodeHead, usize, EpisodeInteraction) -> Result<(), ArchiveError>,
    ) -> Result<(), ArchiveError> {
        self.for_each_interaction_after(0, f)
    }

    /// [`Self::for_each_interaction`] over the episodes stored after upload
    /// number `seq`.
    fn for_each_interaction_after(
        &self,
        seq: i64,
        mut f: impl FnMut(&EpisodeHead, usize, EpisodeInteraction) -> Result<(), ArchiveError>,
    ) -> Result<(), ArchiveError> {
        let mut stmt = self
            .conn
            .prepare(
                "SELECT e.id, e.robot, e.repertoire, e.recorded_at_ms, e.interaction_count,
                        i.idx, i.gait, i.dx, i.dy, i.yaw, i.v, i.omega, i.phi, i.collided, e.seq
                 FROM episodes e JOIN interactions i ON i.episode = e.id
                 WHERE e.seq > ?1
                 ORDER BY e.seq, i.idx",
            )
            .map_err(self.err("reading episodes"))?;
        let mut rows = stmt.query([seq]).map_err(self.err("reading episodes"))?;
        let mut current: Option<(EpisodeHead, usize)> = None;
        let check_complete = |current: &Option<(EpisodeHead, usize)>| match current {
            Some((h, seen)) if *seen != h.interaction_count => Err(ArchiveError::bad_row(
                &self.path,
                format!(
                    "episode {} has {seen} of its {} interactions",
                    h.id, h.interaction_count
                ),
            )),
            _ => Ok(()),
        };
        while let Some(row) = rows.next().map_err(self.err("reading episodes"))? {
            let mut header =
                read_header(row, &self.path).map_err(self.err("reading episodes"))??;
            header.seq = row.get(14).map_err(self.err("reading episodes"))?;
            let (index, interaction) =
                read_interaction(row, 5).map_err(self.err("reading interactions"))?;
            let expected = match &current {
                Some((h, seen)) if h.id == header.id => *seen,
                _ => {
                    check_complete(&current)?;
                    current = Some((header, 0));
                    0
                }
            };
            if index != expected {
                return Err(ArchiveError::bad_row(
                    &self.path,
                    format!(
                        "episode {}: interaction {index} where {expected} was expected",
                        header.id
                    ),
                ));
            }
            if let Some((h, seen)) = current.as_mut() {
                *seen += 1;
                f(h, index, interaction)?;
            }
        }
        check_complete(&current)
    }
}
