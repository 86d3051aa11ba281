//! The archive's test data: deterministic episodes and temporary database
//! files that clean up after themselves (used by archive-proc's own tests and
//! by the multi-process ones).

use dynamics::{ArcParams, Episode, EpisodeId, EpisodeInteraction, RepertoireId};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The repertoire of the test episodes.
pub const REPERTOIRE: RepertoireId = RepertoireId(0x00c0_1ea4_0000_0001);

/// A deterministic episode: robot `robot`, counter `sequence`, `len`
/// interactions whose values depend on all three.
pub fn episode(robot: u32, sequence: u64, len: usize) -> Episode {
    let seed = f64::from(robot) * 0.37 + sequence as f64 * 0.011;
    Episode {
        id: EpisodeId::new(robot, 0, sequence),
        robot,
        repertoire: REPERTOIRE,
        recorded_at_ms: 1_700_000_000_000 + sequence * 60_000,
        interactions: (0..len)
            .map(|i| {
                let t = seed + i as f64 * 0.1;
                EpisodeInteraction {
                    gait: ((robot as usize * 31 + sequence as usize * 7 + i * 13) % 753) as u32,
                    displacement: [t.sin(), -t.cos() / 3.0],
                    yaw_change: (t * 1.7).sin() * 0.9,
                    arc: ArcParams::new(
                        0.05 + t.abs().fract() / 4.0,
                        t.cos() * 0.3,
                        -(t / 2.0).sin(),
                    ),
                    collided: (i + sequence as usize).is_multiple_of(5),
                }
            })
            .collect(),
    }
}

/// A unique path in the temp directory for a database; deletes the file and
/// its WAL and shared-memory files when dropped.
#[derive(Debug)]
pub struct TempDb(PathBuf);

impl TempDb {
    /// A new unique path; `tag` names the test in it.
    pub fn new(tag: &str) -> Self {
        static NEXT: AtomicU64 = AtomicU64::new(0);
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let path = std::env::temp_dir().join(format!(
            "colearn-archive-test-{tag}-{}-{n}-{nanos}.db",
            std::process::id()
        ));
        let db = Self(path);
        db.remove();
        db
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.0
    }

    /// A file beside the database: `suffix` appended to its name.
    pub fn sibling(&self, suffix: &str) -> PathBuf {
        PathBuf::from(format!("{}{suffix}", self.0.display()))
    }

    fn remove(&self) {
        for suffix in ["", "-wal", "-shm", "-journal", ".csv"] {
            let _ = std::fs::remove_file(self.sibling(suffix));
        }
    }
}

impl Drop for TempDb {
    fn drop(&mut self) {
        self.remove();
    }
}
