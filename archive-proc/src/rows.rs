//! Reading and writing the archive's rows: the mapping between
//! [`Episode`]s and the tables of [`crate::schema`].

use crate::error::ArchiveError;
use crate::store::RepertoireBinding;
use dynamics::{ArcParams, Episode, EpisodeId, EpisodeInteraction, RepertoireId};
use rusqlite::{Connection, OptionalExtension, Row, params};
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

/// Milliseconds since the unix epoch now (0 if the clock is before it).
pub(crate) fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_millis()).unwrap_or(i64::MAX))
}

/// An episode's header as [`Archive::for_each_interaction`] reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct EpisodeHead {
    pub id: EpisodeId,
    pub robot: u32,
    pub repertoire: RepertoireId,
    pub recorded_at_ms: u64,
    pub interaction_count: usize,
    /// The upload number (`seq`), where the query selected it (0 if not).
    pub seq: i64,
}

pub(crate) fn decode_id(path: &Path, bytes: &[u8]) -> Result<EpisodeId, ArchiveError> {
    <[u8; 16]>::try_from(bytes)
        .map(EpisodeId::from_be_bytes)
        .map_err(|_| ArchiveError::bad_row(path, format!("an episode id of {} bytes", bytes.len())))
}

/// Reads columns 0..5 (id, robot, repertoire, recorded_at_ms,
/// interaction_count). The outer error is SQLite's, the inner one a value
/// the schema should have refused.
pub(crate) fn read_header(
    row: &Row<'_>,
    path: &Path,
) -> rusqlite::Result<Result<EpisodeHead, ArchiveError>> {
    let id = row.get_ref(0)?.as_blob()?;
    let id = match decode_id(path, id) {
        Ok(id) => id,
        Err(e) => return Ok(Err(e)),
    };
    let recorded: i64 = row.get(3)?;
    let count: i64 = row.get(4)?;
    let (Ok(recorded_at_ms), Ok(interaction_count)) =
        (u64::try_from(recorded), usize::try_from(count))
    else {
        return Ok(Err(ArchiveError::bad_row(
            path,
            format!(
                "episode {id}: recorded_at_ms {recorded} or interaction_count {count} out of range"
            ),
        )));
    };
    Ok(Ok(EpisodeHead {
        id,
        robot: row.get(1)?,
        repertoire: RepertoireId(row.get::<_, i64>(2)? as u64),
        recorded_at_ms,
        interaction_count,
        seq: 0,
    }))
}

/// Reads (idx, gait, dx, dy, yaw, v, omega, phi, collided) from column `at`.
pub(crate) fn read_interaction(
    row: &Row<'_>,
    at: usize,
) -> rusqlite::Result<(usize, EpisodeInteraction)> {
    // A negative index (refused by the schema) reads as usize::MAX, which no
    // caller expects: it is reported as a misnumbered interaction.
    let index = usize::try_from(row.get::<_, i64>(at)?).unwrap_or(usize::MAX);
    Ok((
        index,
        EpisodeInteraction {
            gait: row.get(at + 1)?,
            displacement: [row.get(at + 2)?, row.get(at + 3)?],
            yaw_change: row.get(at + 4)?,
            arc: ArcParams::new(row.get(at + 5)?, row.get(at + 6)?, row.get(at + 7)?),
            collided: row.get(at + 8)?,
        },
    ))
}

/// A count or sum column as u64 (they are never negative).
pub(crate) fn nonnegative(row: &Row<'_>, at: usize) -> rusqlite::Result<u64> {
    Ok(row.get::<_, i64>(at)?.max(0) as u64)
}

pub(crate) fn read_binding(
    conn: &Connection,
    path: &Path,
) -> Result<Option<RepertoireBinding>, ArchiveError> {
    conn.query_row(
        "SELECT repertoire, gaits FROM archive_meta WHERE singleton = 1",
        [],
        |r| {
            Ok(RepertoireBinding {
                id: RepertoireId(r.get::<_, i64>(0)? as u64),
                gaits: r.get(1)?,
            })
        },
    )
    .optional()
    .map_err(ArchiveError::at(path, "reading the repertoire binding"))
}

pub(crate) fn load_episode(
    conn: &Connection,
    path: &Path,
    id: EpisodeId,
) -> Result<Option<Episode>, ArchiveError> {
    let e = || ArchiveError::at(path, "reading an episode");
    let key = id.to_be_bytes();
    let mut stmt = conn
        .prepare_cached(
            "SELECT id, robot, repertoire, recorded_at_ms, interaction_count
             FROM episodes WHERE id = ?1",
        )
        .map_err(e())?;
    let Some(header) = stmt
        .query_row([&key[..]], |row| read_header(row, path))
        .optional()
        .map_err(e())?
        .transpose()?
    else {
        return Ok(None);
    };
    let mut stmt = conn
        .prepare_cached(
            "SELECT idx, gait, dx, dy, yaw, v, omega, phi, collided
             FROM interactions WHERE episode = ?1 ORDER BY idx",
        )
        .map_err(e())?;
    let mut interactions = Vec::with_capacity(
        header
            .interaction_count
            .min(dynamics::episode::MAX_INTERACTIONS),
    );
    let rows = stmt
        .query_map([&key[..]], |row| read_interaction(row, 0))
        .map_err(e())?;
    for (expected, row) in rows.enumerate() {
        let (index, interaction) = row.map_err(e())?;
        if index != expected {
            return Err(ArchiveError::bad_row(
                path,
                format!("episode {id}: interaction {index} where {expected} was expected"),
            ));
        }
        interactions.push(interaction);
    }
    if interactions.len() != header.interaction_count {
        return Err(ArchiveError::bad_row(
            path,
            format!(
                "episode {id} has {} of its {} interactions",
                interactions.len(),
                header.interaction_count
            ),
        ));
    }
    Ok(Some(Episode {
        id: header.id,
        robot: header.robot,
        repertoire: header.repertoire,
        recorded_at_ms: header.recorded_at_ms,
        interactions,
    }))
}

pub(crate) fn insert_episode(
    conn: &Connection,
    path: &Path,
    episode: &Episode,
) -> Result<(), ArchiveError> {
    let e = || ArchiveError::at(path, "writing an episode");
    let key = episode.id.to_be_bytes();
    // Both conversions were checked by Episode::validate.
    let recorded = i64::try_from(episode.recorded_at_ms).unwrap_or(i64::MAX);
    let count = i64::try_from(episode.interactions.len()).unwrap_or(i64::MAX);
    conn.prepare_cached(
        "INSERT INTO episodes (id, robot, repertoire, recorded_at_ms, stored_at_ms, interaction_count)
         VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
    )
    .and_then(|mut stmt| {
        stmt.execute(params![
            &key[..],
            episode.robot,
            episode.repertoire.0 as i64,
            recorded,
            now_ms(),
            count
        ])
    })
    .map_err(e())?;
    let mut stmt = conn
        .prepare_cached(
            "INSERT INTO interactions (episode, idx, gait, dx, dy, yaw, v, omega, phi, collided)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)",
        )
        .map_err(e())?;
    for (index, x) in episode.interactions.iter().enumerate() {
        stmt.execute(params![
            &key[..],
            index as i64,
            x.gait,
            x.displacement[0],
            x.displacement[1],
            x.yaw_change,
            x.arc.v,
            x.arc.omega,
            x.arc.phi,
            x.collided
        ])
        .map_err(e())?;
    }
    Ok(())
}

/// A short account of how two episodes under one id differ.
pub(crate) fn describe_difference(stored: &Episode, offered: &Episode) -> String {
    if stored.robot != offered.robot {
        return format!("robot {} stored, {} offered", stored.robot, offered.robot);
    }
    if stored.recorded_at_ms != offered.recorded_at_ms {
        return format!(
            "recorded at {} ms stored, {} ms offered",
            stored.recorded_at_ms, offered.recorded_at_ms
        );
    }
    if stored.interactions.len() != offered.interactions.len() {
        return format!(
            "{} interactions stored, {} offered",
            stored.interactions.len(),
            offered.interactions.len()
        );
    }
    match stored
        .interactions
        .iter()
        .zip(&offered.interactions)
        .position(|(a, b)| a != b)
    {
        Some(i) => format!("interaction {i} differs"),
        None => "the repertoire differs".to_owned(),
    }
}
