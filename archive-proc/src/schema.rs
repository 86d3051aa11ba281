//! The archive's schema and its migrations.
//!
//! The file is marked as a colearn archive by SQLite's `application_id`
//! header field ([`APPLICATION_ID`]), and its schema version is the single row
//! of the `schema_version` table. [`MIGRATIONS`]`[i]` takes the schema from
//! version `i` to `i + 1`; opening an archive applies the missing ones in one
//! transaction, so a file is always at some whole version. To change the
//! schema, append a migration: never edit a released one.
//!
//! Version 1:
//!
//! - `archive_meta`: one row, the repertoire the archive holds episodes of
//!   (its [`dynamics::RepertoireId`] as a signed 64-bit integer of the same
//!   bits) and, once known, its gait count.
//! - `episodes`: one row per episode. `seq` (the rowid) is the upload order;
//!   `id` (16 bytes, big-endian [`dynamics::EpisodeId`]) is the unique key
//!   robots name episodes by. `interaction_count` lets a reader check it has
//!   every interaction.
//! - `interactions`: keyed by (`episode`, `idx`), `episode` referencing
//!   `episodes(id)`; a `WITHOUT ROWID` table, so an episode's interactions
//!   are stored together in index order.
//!
//! Tables are `STRICT`: SQLite refuses a value of the wrong type instead of
//! storing it.

use crate::error::ArchiveError;
use rusqlite::{Connection, OptionalExtension};
use std::path::Path;

/// `PRAGMA application_id` of a colearn archive: "CLAR" in ASCII.
pub const APPLICATION_ID: i32 = 0x434c_4152;

/// The schema version this build writes.
pub const SCHEMA_VERSION: i64 = MIGRATIONS.len() as i64;

/// The migrations: entry `i` takes version `i` to `i + 1`.
pub const MIGRATIONS: &[&str] = &[
    // 0 -> 1: the first schema.
    "
    CREATE TABLE schema_version (
        version INTEGER NOT NULL
    ) STRICT;
    CREATE TABLE archive_meta (
        singleton INTEGER PRIMARY KEY CHECK (singleton = 1),
        repertoire INTEGER NOT NULL,
        gaits INTEGER CHECK (gaits IS NULL OR gaits BETWEEN 0 AND 4294967295)
    ) STRICT;
    CREATE TABLE episodes (
        seq INTEGER PRIMARY KEY,
        id BLOB NOT NULL UNIQUE CHECK (length(id) = 16),
        robot INTEGER NOT NULL CHECK (robot BETWEEN 0 AND 4294967295),
        repertoire INTEGER NOT NULL,
        recorded_at_ms INTEGER NOT NULL CHECK (recorded_at_ms >= 0),
        stored_at_ms INTEGER NOT NULL,
        interaction_count INTEGER NOT NULL CHECK (interaction_count > 0)
    ) STRICT;
    CREATE INDEX episodes_by_robot ON episodes (robot, seq);
    CREATE TABLE interactions (
        episode BLOB NOT NULL REFERENCES episodes (id),
        idx INTEGER NOT NULL CHECK (idx >= 0),
        gait INTEGER NOT NULL CHECK (gait BETWEEN 0 AND 4294967295),
        dx REAL NOT NULL,
        dy REAL NOT NULL,
        yaw REAL NOT NULL,
        v REAL NOT NULL,
        omega REAL NOT NULL,
        phi REAL NOT NULL,
        collided INTEGER NOT NULL CHECK (collided IN (0, 1)),
        PRIMARY KEY (episode, idx)
    ) STRICT, WITHOUT ROWID;
    ",
    // 1 -> 2: the true environment of generated episodes (Table I's data),
    // kept to evaluate a clustering; the clustering never reads it.
    "
    CREATE TABLE episode_labels (
        episode BLOB PRIMARY KEY REFERENCES episodes (id),
        label TEXT NOT NULL,
        damaged_leg INTEGER CHECK (damaged_leg IS NULL OR damaged_leg BETWEEN 1 AND 4),
        friction REAL NOT NULL,
        torque_scale REAL NOT NULL
    ) STRICT, WITHOUT ROWID;
    ",
];

/// Whether a table exists.
fn has_table(conn: &Connection, path: &Path, name: &str) -> Result<bool, ArchiveError> {
    conn.query_row(
        "SELECT 1 FROM sqlite_schema WHERE type = 'table' AND name = ?1",
        [name],
        |_| Ok(()),
    )
    .optional()
    .map(|found| found.is_some())
    .map_err(ArchiveError::at(path, "reading the schema"))
}

/// Checks the file is a colearn archive (or, when `create`, an empty file
/// that can become one) and brings its schema to [`SCHEMA_VERSION`].
/// Returns the version found before migrating (0 for a new archive).
pub(crate) fn migrate(
    conn: &mut Connection,
    path: &Path,
    create: bool,
) -> Result<i64, ArchiveError> {
    let not_archive = |reason: &str| ArchiveError::NotAnArchive {
        path: path.to_path_buf(),
        reason: reason.to_owned(),
    };
    // Reading the header is the first access to the file: a non-database
    // fails here.
    let application_id: i32 = conn
        .query_row("PRAGMA application_id", [], |r| r.get(0))
        .map_err(ArchiveError::at(path, "reading the header"))?;
    let objects: i64 = conn
        .query_row("SELECT count(*) FROM sqlite_schema", [], |r| r.get(0))
        .map_err(ArchiveError::at(path, "reading the schema"))?;
    match (application_id, objects) {
        (APPLICATION_ID, _) => {}
        (0, 0) if create => {}
        (0, 0) => return Err(not_archive("the database is empty")),
        (0, _) => return Err(not_archive("an SQLite database of another application")),
        (other, _) => {
            return Err(not_archive(&format!(
                "an SQLite database with application_id {other:#010x}, not colearn's {APPLICATION_ID:#010x}"
            )));
        }
    }

    // Up to date (the common case): done without taking the write lock, so
    // a reader opening the archive never waits for, or blocks, the writer.
    if application_id == APPLICATION_ID && has_table(conn, path, "schema_version")? {
        let version: Option<i64> = conn
            .query_row("SELECT version FROM schema_version", [], |r| r.get(0))
            .optional()
            .map_err(ArchiveError::at(path, "reading the schema version"))?;
        if version == Some(SCHEMA_VERSION) {
            return Ok(SCHEMA_VERSION);
        }
    }

    // Otherwise decide again under the write lock, and migrate.
    let tx = conn
        .transaction_with_behavior(rusqlite::TransactionBehavior::Immediate)
        .map_err(ArchiveError::at(path, "starting the migration"))?;
    let found = if has_table(&tx, path, "schema_version")? {
        tx.query_row("SELECT version FROM schema_version", [], |r| r.get(0))
            .optional()
            .map_err(ArchiveError::at(path, "reading the schema version"))?
            .ok_or_else(|| ArchiveError::bad_row(path, "the schema_version table is empty"))?
    } else if application_id == APPLICATION_ID {
        return Err(ArchiveError::bad_row(
            path,
            "marked as a colearn archive but has no schema_version table",
        ));
    } else {
        0
    };
    if found > SCHEMA_VERSION {
        return Err(ArchiveError::SchemaTooNew {
            path: path.to_path_buf(),
            found,
            supported: SCHEMA_VERSION,
        });
    }
    if found < 0 {
        return Err(ArchiveError::bad_row(
            path,
            format!("schema version {found}"),
        ));
    }
    if found < SCHEMA_VERSION {
        for (version, migration) in MIGRATIONS.iter().enumerate().skip(found as usize) {
            tracing::info!(path = %path.display(), from = version, "migrating the archive schema");
            tx.execute_batch(migration)
                .map_err(ArchiveError::at(path, "migrating the schema"))?;
        }
        tx.execute("DELETE FROM schema_version", [])
            .and_then(|_| {
                tx.execute(
                    "INSERT INTO schema_version (version) VALUES (?1)",
                    [SCHEMA_VERSION],
                )
            })
            .and_then(|_| tx.pragma_update(None, "application_id", APPLICATION_ID))
            .map_err(ArchiveError::at(path, "recording the schema version"))?;
    }
    tx.commit()
        .map_err(ArchiveError::at(path, "committing the migration"))?;
    Ok(found)
}
