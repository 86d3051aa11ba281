//! Checking and summarising an archive: [`Archive::quick_check`],
//! [`Archive::verify`] and [`Archive::stats`].

use crate::error::ArchiveError;
use crate::rows::{decode_id, nonnegative};
use crate::store::{Archive, RepertoireBinding};
use rusqlite::OptionalExtension;

/// Counts over an archive.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ArchiveStats {
    /// Schema version of the file.
    pub schema_version: i64,
    /// The repertoire, if any episode or binding fixed it.
    pub repertoire: Option<RepertoireBinding>,
    /// Episodes stored.
    pub episodes: u64,
    /// Interactions stored.
    pub interactions: u64,
    /// Interactions that collided.
    pub collisions: u64,
    /// Per robot: (robot, episodes, interactions), by robot id.
    pub robots: Vec<(u32, u64, u64)>,
    /// Earliest and latest `recorded_at_ms`.
    pub recorded_ms: Option<(u64, u64)>,
    /// When the last episode was stored, unix ms.
    pub last_stored_ms: Option<i64>,
}

impl Archive {
    /// SQLite's `PRAGMA quick_check`: page and b-tree structure, `NOT NULL`
    /// and `CHECK` constraints. Damage is [`ArchiveError::Corrupt`].
    pub fn quick_check(&self) -> Result<(), ArchiveError> {
        self.pragma_check("PRAGMA quick_check")
    }

    /// A full check: SQLite's `PRAGMA integrity_check` (quick_check plus
    /// index contents), foreign keys, and that every episode has exactly its
    /// `interaction_count` interactions, numbered from 0.
    pub fn verify(&self) -> Result<(), ArchiveError> {
        self.pragma_check("PRAGMA integrity_check")?;
        let dangling: i64 = self
            .conn
            .query_row("SELECT count(*) FROM pragma_foreign_key_check", [], |r| {
                r.get(0)
            })
            .map_err(self.err("checking foreign keys"))?;
        if dangling > 0 {
            return Err(ArchiveError::bad_row(
                &self.path,
                format!("{dangling} interactions of no stored episode"),
            ));
        }
        let bad: Option<Vec<u8>> = self
            .conn
            .query_row(
                "SELECT e.id FROM episodes e LEFT JOIN (
                     SELECT episode, count(*) AS n, min(idx) AS lo, max(idx) AS hi
                     FROM interactions GROUP BY episode
                 ) i ON i.episode = e.id
                 WHERE i.n IS NULL OR i.n != e.interaction_count OR i.lo != 0
                    OR i.hi != e.interaction_count - 1
                 LIMIT 1",
                [],
                |r| r.get(0),
            )
            .optional()
            .map_err(self.err("checking interaction counts"))?;
        match bad {
            None => Ok(()),
            Some(id) => Err(ArchiveError::bad_row(
                &self.path,
                format!(
                    "episode {} does not hold its interactions 0..interaction_count",
                    decode_id(&self.path, &id)?
                ),
            )),
        }
    }

    fn pragma_check(&self, pragma: &'static str) -> Result<(), ArchiveError> {
        let mut stmt = self
            .conn
            .prepare(pragma)
            .map_err(self.err("checking the file"))?;
        let problems: Vec<String> = stmt
            .query_map([], |r| r.get::<_, String>(0))
            .and_then(|rows| rows.take(5).collect())
            .map_err(self.err("checking the file"))?;
        if problems.len() == 1 && problems[0] == "ok" {
            Ok(())
        } else {
            Err(ArchiveError::Corrupt {
                path: self.path.clone(),
                detail: problems.join("; "),
            })
        }
    }

    /// Counts for `archive-proc stats`.
    pub fn stats(&self) -> Result<ArchiveStats, ArchiveError> {
        let e = || self.err("computing statistics");
        let version: i64 = self
            .conn
            .query_row("SELECT version FROM schema_version", [], |r| r.get(0))
            .map_err(e())?;
        let (episodes, first, last, last_stored): (u64, Option<i64>, Option<i64>, Option<i64>) =
            self.conn
                .query_row(
                    "SELECT count(*), min(recorded_at_ms), max(recorded_at_ms), max(stored_at_ms)
                     FROM episodes",
                    [],
                    |r| Ok((nonnegative(r, 0)?, r.get(1)?, r.get(2)?, r.get(3)?)),
                )
                .map_err(e())?;
        let (interactions, collisions): (u64, Option<u64>) = self
            .conn
            .query_row(
                "SELECT count(*), sum(collided) FROM interactions",
                [],
                |r| {
                    Ok((
                        nonnegative(r, 0)?,
                        r.get::<_, Option<i64>>(1)?.map(|n| n.max(0) as u64),
                    ))
                },
            )
            .map_err(e())?;
        let mut stmt = self
            .conn
            .prepare(
                "SELECT robot, count(*), sum(interaction_count) FROM episodes
                 GROUP BY robot ORDER BY robot",
            )
            .map_err(e())?;
        let robots = stmt
            .query_map([], |r| {
                Ok((r.get(0)?, nonnegative(r, 1)?, nonnegative(r, 2)?))
            })
            .and_then(|rows| rows.collect::<Result<Vec<_>, _>>())
            .map_err(e())?;
        let recorded_ms = match (first, last) {
            (Some(a), Some(b)) => Some((a.max(0) as u64, b.max(0) as u64)),
            _ => None,
        };
        Ok(ArchiveStats {
            schema_version: version,
            repertoire: self.repertoire()?,
            episodes,
            interactions,
            collisions: collisions.unwrap_or(0),
            robots,
            recorded_ms,
            last_stored_ms: last_stored,
        })
    }
}
