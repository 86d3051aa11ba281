//! A spool: each episode waiting for the archive in a file of its own,
//! written (atomically, synced) before its upload starts and removed only
//! once the archive has answered that it holds it. An archive that is down,
//! a process that is killed, a run that ends before the archive answers:
//! the episode is still on disk, and the next process with the same spool
//! uploads it first. Nothing a robot experienced is lost.
//!
//! Two processes keep one: the simulator (`sim-proc serve`, towards the
//! archive's local upload service) and, on a robot's host far from its
//! archive, the uplink (`uplink-proc`, towards the archive over zenoh).
//! It knows episodes and files, nothing of either transport.
//!
//! Files are `<episode id>.episode` (dynamics' artifact format: magic,
//! version, CRC). An episode the archive refused for good is renamed
//! `.rejected`, a file that does not decode `.corrupt`: kept for a person to
//! look at, never uploaded again, never deleted.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use dynamics::{Episode, EpisodeId};

const WAITING: &str = "episode";
const REJECTED: &str = "rejected";
const CORRUPT: &str = "corrupt";

/// A directory of episodes waiting for the archive.
#[derive(Clone, Debug)]
pub struct Spool {
    dir: PathBuf,
}

impl Spool {
    /// The spool in `dir` (created if missing). The half-written files of
    /// a predecessor killed while it spooled are removed: the episode they
    /// held is spooled again from its journal, or was never answered.
    pub fn open(dir: impl Into<PathBuf>) -> Result<Self> {
        let dir = dir.into();
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create the spool {}", dir.display()))?;
        let removed = dynamics::artifact::remove_stale_temporaries(&dir)
            .with_context(|| format!("cannot clean the spool {}", dir.display()))?;
        if removed > 0 {
            tracing::info!(
                "removed {removed} half-written file(s) a killed process left in the spool {}",
                dir.display()
            );
        }
        Ok(Self { dir })
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn path(&self, id: EpisodeId, extension: &str) -> PathBuf {
        self.dir.join(format!("{id}.{extension}"))
    }

    /// Writes `episode` to the spool; when this returns it is on disk.
    pub fn keep(&self, episode: &Episode) -> Result<PathBuf> {
        let path = self.path(episode.id, WAITING);
        dynamics::artifact::save(episode, &path)?;
        Ok(path)
    }

    /// The archive holds episode `id`: its file goes.
    pub fn forget(&self, id: EpisodeId) -> Result<()> {
        let path = self.path(id, WAITING);
        match std::fs::remove_file(&path) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(e).with_context(|| format!("cannot remove {}", path.display())),
        }
    }

    /// The archive refused episode `id` for good: its file is set aside as
    /// `.rejected` (kept, not uploaded again). Returns the new path.
    pub fn set_aside(&self, id: EpisodeId) -> Result<PathBuf> {
        let from = self.path(id, WAITING);
        let to = self.path(id, REJECTED);
        std::fs::rename(&from, &to)
            .with_context(|| format!("cannot rename {} to {}", from.display(), to.display()))?;
        Ok(to)
    }

    /// The episodes still waiting, by id. A file that does not decode is
    /// renamed `.corrupt` and reported in the second list.
    pub fn waiting(&self) -> Result<(Vec<Episode>, Vec<PathBuf>)> {
        let mut episodes = Vec::new();
        let mut corrupt = Vec::new();
        let entries = std::fs::read_dir(&self.dir)
            .with_context(|| format!("cannot read the spool {}", self.dir.display()))?;
        for entry in entries {
            let path = entry?.path();
            if path.extension().and_then(|e| e.to_str()) != Some(WAITING) {
                continue;
            }
            match dynamics::artifact::load::<Episode>(&path) {
                Ok(e) => episodes.push(e),
                Err(_) => {
                    let to = path.with_extension(CORRUPT);
                    std::fs::rename(&path, &to).with_context(|| {
                        format!("cannot rename {} to {}", path.display(), to.display())
                    })?;
                    corrupt.push(to);
                }
            }
        }
        episodes.sort_by_key(|e| e.id);
        Ok((episodes, corrupt))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamics::{ArcParams, EpisodeInteraction, RepertoireId};

    fn episode(sequence: u64) -> Episode {
        Episode {
            id: EpisodeId::new(2, 9, sequence),
            robot: 2,
            repertoire: RepertoireId(5),
            recorded_at_ms: 1_000 + sequence,
            interactions: vec![EpisodeInteraction {
                gait: 3,
                displacement: [0.5, -0.1],
                yaw_change: 0.2,
                arc: ArcParams::new(0.1, 0.05, 0.0),
                collided: false,
            }],
        }
    }

    #[test]
    fn episodes_wait_until_forgotten_and_bad_files_are_set_aside() {
        let dir = std::env::temp_dir().join(format!("colearn-spool-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let spool = Spool::open(&dir).unwrap();
        for s in [3, 1, 2] {
            spool.keep(&episode(s)).unwrap();
        }
        let (waiting, corrupt) = spool.waiting().unwrap();
        assert!(corrupt.is_empty());
        assert_eq!(waiting, vec![episode(1), episode(2), episode(3)]);

        spool.forget(episode(1).id).unwrap();
        spool.forget(episode(1).id).unwrap(); // already gone: fine
        let rejected = spool.set_aside(episode(2).id).unwrap();
        assert!(rejected.exists());
        // A truncated file.
        let path = spool.keep(&episode(4)).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();

        let (waiting, corrupt) = spool.waiting().unwrap();
        assert_eq!(waiting, vec![episode(3)]);
        assert_eq!(corrupt, vec![path.with_extension("corrupt")]);
        assert!(corrupt[0].exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
