//! The archive's errors. Every variant names the database file, so a message
//! read in a log says which archive it is about.

use dynamics::{EpisodeError, EpisodeId, RepertoireId};
use rusqlite::ErrorCode;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// What can go wrong with an archive.
#[derive(Debug, Error)]
pub enum ArchiveError {
    /// The file is missing (when opening an existing archive).
    #[error("{}: no such archive file", path.display())]
    Missing {
        /// The database file.
        path: PathBuf,
    },
    /// SQLite could not open the file at all (a directory, no permission, ...).
    #[error("{}: cannot open the archive: {source}", path.display())]
    Open {
        /// The database file.
        path: PathBuf,
        /// What SQLite said.
        source: rusqlite::Error,
    },
    /// The file is not an SQLite database, or is one that is not a colearn
    /// archive (another application's, or empty when an archive was expected).
    #[error("{}: not a colearn archive: {reason}", path.display())]
    NotAnArchive {
        /// The database file.
        path: PathBuf,
        /// Why not.
        reason: String,
    },
    /// SQLite found the file damaged (truncated, overwritten, ...).
    #[error("{}: the archive is corrupt: {detail}", path.display())]
    Corrupt {
        /// The database file.
        path: PathBuf,
        /// What is damaged.
        detail: String,
    },
    /// The archive was written by a newer build with a newer schema.
    #[error(
        "{}: schema version {found} is newer than this build supports ({supported})",
        path.display()
    )]
    SchemaTooNew {
        /// The database file.
        path: PathBuf,
        /// Version in the file.
        found: i64,
        /// Newest version this build knows.
        supported: i64,
    },
    /// SQLite refused a setting the archive relies on (e.g. WAL mode on a
    /// file system without shared memory).
    #[error("{}: cannot set up the archive: {detail}", path.display())]
    Setup {
        /// The database file.
        path: PathBuf,
        /// What failed.
        detail: String,
    },
    /// The episode failed validation.
    #[error("{}: episode {id} refused: {source}", path.display())]
    InvalidEpisode {
        /// The database file.
        path: PathBuf,
        /// The episode.
        id: EpisodeId,
        /// Why.
        source: EpisodeError,
    },
    /// The episode uses another repertoire than the archive's.
    #[error(
        "{}: episode {id} is of repertoire {found}, but the archive holds repertoire {expected}",
        path.display()
    )]
    WrongRepertoire {
        /// The database file.
        path: PathBuf,
        /// The episode.
        id: EpisodeId,
        /// The archive's repertoire.
        expected: RepertoireId,
        /// The episode's.
        found: RepertoireId,
    },
    /// The archive is already bound to another repertoire or gait count.
    #[error("{}: cannot bind the archive to repertoire {requested}: {reason}", path.display())]
    Binding {
        /// The database file.
        path: PathBuf,
        /// The repertoire asked for.
        requested: RepertoireId,
        /// Why not.
        reason: String,
    },
    /// A different episode is already stored under this id.
    #[error(
        "{}: a different episode is already stored under id {id} ({detail})",
        path.display()
    )]
    Conflict {
        /// The database file.
        path: PathBuf,
        /// The id.
        id: EpisodeId,
        /// How the two differ.
        detail: String,
    },
    /// A stored row breaks the schema's invariants.
    #[error("{}: invalid stored data: {detail}", path.display())]
    BadRow {
        /// The database file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },
    /// Any other SQLite failure (busy, I/O, disk full, ...), with the
    /// operation it interrupted.
    #[error("{}: {operation}: {source}", path.display())]
    Sqlite {
        /// The database file.
        path: PathBuf,
        /// What the archive was doing.
        operation: &'static str,
        /// What SQLite said.
        source: rusqlite::Error,
    },
    /// Writing an export failed.
    #[error("{}: writing the export: {source}", path.display())]
    Export {
        /// The database file exported.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl ArchiveError {
    /// Classifies an SQLite error met while doing `operation` on `path`:
    /// damage and non-databases get their own variants, the rest is
    /// [`ArchiveError::Sqlite`].
    pub(crate) fn sqlite(path: &Path, operation: &'static str, source: rusqlite::Error) -> Self {
        let path = path.to_path_buf();
        match source.sqlite_error_code() {
            Some(ErrorCode::NotADatabase) => Self::NotAnArchive {
                path,
                reason: format!("not an SQLite database ({source})"),
            },
            Some(ErrorCode::DatabaseCorrupt) => Self::Corrupt {
                path,
                detail: format!("{operation}: {source}"),
            },
            _ => Self::Sqlite {
                path,
                operation,
                source,
            },
        }
    }

    /// A closure mapping an SQLite error with [`Self::sqlite`].
    pub(crate) fn at<'a>(
        path: &'a Path,
        operation: &'static str,
    ) -> impl FnOnce(rusqlite::Error) -> Self + 'a {
        move |source| Self::sqlite(path, operation, source)
    }

    /// An [`ArchiveError::BadRow`].
    pub(crate) fn bad_row(path: &Path, detail: impl Into<String>) -> Self {
        Self::BadRow {
            path: path.to_path_buf(),
            detail: detail.into(),
        }
    }
}
