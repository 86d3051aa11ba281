//! The simulator's journal: what a restarted simulator needs to resume the
//! run at the step it was in.
//!
//! A gait execution starts from a reset pose (Sec. V-A), so between steps the
//! robot's state is its pose, its step count and its records: every executed
//! step is appended here *before* its messages go out, and a replacement
//! process replays the file to the same world, bit for bit (the physics is
//! deterministic, the perturbation seeded per step). A step the journal does
//! not hold was therefore never published, and is executed again, with the
//! same outcome, when its command arrives.
//!
//! Each step is a `write(2)`, not an fsync: it survives the process being
//! killed (the page cache holds it), which is the fault a supervisor
//! restarts from. The file is synced at each episode's end, and finished
//! episodes also live in the upload spool. A machine crash can lose the
//! episode in progress; the run is then started again.
//!
//! Format: the magic, then frames of `[len: u32 LE][crc32: u32 LE][postcard]`;
//! the first frame is the [`JournalHeader`] (written with the magic to a
//! temporary file that is then renamed, so a journal always has its header),
//! the rest [`JournalEntry`]s. An incomplete last frame (the kill came
//! mid-write: what it held was never published) is dropped on open; a
//! complete frame that does not check or decode is corruption, an error, and
//! nothing is cut.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use dynamics::RepertoireId;
use maze::Pose;
use robot::Environment;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::world::StepRecord;

// 2: step records carry the predicted turn (postcard is not self-describing:
// a journal of another layout must be refused, not misread).
const MAGIC: &[u8; 8] = b"COLJRNL2";
/// Larger frames are corruption, not a step (a step's record is orders of
/// magnitude smaller; see `docs/measurements.md`).
const MAX_FRAME: u32 = 16 << 20;

/// What run a journal belongs to: a replacement resumes only the same run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JournalHeader {
    /// The robot.
    pub robot: u32,
    /// The repertoire executed.
    pub repertoire: RepertoireId,
    /// The environment.
    pub environment: Environment,
    /// Every episode's start and perturbation seed.
    pub plan: Vec<(Pose, u64)>,
    /// Step budget per episode.
    pub max_steps: usize,
    /// The session of the run's episode ids: a replacement uploads its
    /// episodes under the same ids, so the archive stores each once.
    pub session: u32,
}

impl JournalHeader {
    /// Whether `other` is the same run (the session is the journal's to keep).
    pub fn same_run(&self, other: &JournalHeader) -> bool {
        let strip = |h: &JournalHeader| JournalHeader {
            session: 0,
            ..h.clone()
        };
        strip(self) == strip(other)
    }
}

/// One thing that happened in the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum JournalEntry {
    /// A step of `episode` was executed.
    Step {
        /// The episode's index in the run.
        episode: u64,
        /// What the step did.
        record: StepRecord,
        /// Whether it reached the exit (which ends the episode).
        reached_exit: bool,
    },
    /// `episode` is over and was handed to the uploads, stamped
    /// `recorded_at_ms` (kept, so a replacement uploads the same episode).
    Finished {
        /// The episode's index in the run.
        episode: u64,
        /// Its upload timestamp.
        recorded_at_ms: u64,
    },
}

/// Why a journal cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    /// Reading or writing the file failed.
    #[error("{path}: {source}")]
    Io {
        /// The journal.
        path: PathBuf,
        /// What failed.
        source: std::io::Error,
    },
    /// The file is not a journal, or its header is unreadable.
    #[error("{path} is not a simulator journal ({why})")]
    NotAJournal {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// An entry could not be encoded.
    #[error("cannot encode a journal entry: {0}")]
    Encode(#[from] postcard::Error),
}

/// An open journal, appending.
#[derive(Debug)]
pub struct Journal {
    file: File,
    path: PathBuf,
    /// One frame's bytes, reused by every append (no allocation per step).
    buffer: Vec<u8>,
}

impl Journal {
    /// Starts a new journal at `path` (replacing any), for the run `header`.
    pub fn create(path: &Path, header: &JournalHeader) -> Result<Self, JournalError> {
        let io = |source| JournalError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut first = Vec::new();
        encode_frame(header, &mut first)?;
        first.splice(0..0, MAGIC.iter().copied());
        let temporary = path.with_extension("journal-new");
        {
            let mut file = File::create(&temporary).map_err(io)?;
            file.write_all(&first).map_err(io)?;
            file.sync_all().map_err(io)?;
        }
        std::fs::rename(&temporary, path).map_err(io)?;
        let file = OpenOptions::new().append(true).open(path).map_err(io)?;
        Ok(Self {
            file,
            path: path.to_path_buf(),
            buffer: Vec::new(),
        })
    }

    /// The header of the journal at `path`, without opening it for writing;
    /// `None` if there is no file.
    pub fn read_header(path: &Path) -> Result<Option<JournalHeader>, JournalError> {
        if !path.exists() {
            return Ok(None);
        }
        let bytes = std::fs::read(path).map_err(|source| JournalError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let body = bytes
            .strip_prefix(MAGIC)
            .ok_or_else(|| JournalError::NotAJournal {
                path: path.to_path_buf(),
                why: "no magic".into(),
            })?;
        match (FrameReader { bytes: body }).next_frame() {
            Some(Ok(h)) => Ok(Some(h)),
            _ => Err(JournalError::NotAJournal {
                path: path.to_path_buf(),
                why: "no readable header".into(),
            }),
        }
    }

    /// Opens the journal at `path` to go on appending: its header and every
    /// whole entry, in order. A torn or corrupt tail is cut off (and said
    /// so in the log): what it held was never published.
    pub fn open(path: &Path) -> Result<(Self, JournalHeader, Vec<JournalEntry>), JournalError> {
        let io = |source| JournalError::Io {
            path: path.to_path_buf(),
            source,
        };
        let not = |why: &str| JournalError::NotAJournal {
            path: path.to_path_buf(),
            why: why.to_string(),
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(io)?;
        let mut bytes = Vec::new();
        file.read_to_end(&mut bytes).map_err(io)?;
        let Some(body) = bytes.strip_prefix(MAGIC) else {
            return Err(not("no magic"));
        };
        let mut at = MAGIC.len();
        let mut frames = FrameReader { bytes: body };
        let header: JournalHeader = match frames.next_frame() {
            Some(Ok(h)) => h,
            _ => return Err(not("no readable header")),
        };
        at += frames.consumed(body);
        let mut entries = Vec::new();
        while !frames.bytes.is_empty() {
            match frames.next_frame::<JournalEntry>() {
                Some(Ok(e)) => {
                    entries.push(e);
                    at = MAGIC.len() + frames.consumed(body);
                }
                Some(Err(())) => {
                    return Err(not(&format!(
                        "entry {} is corrupt or of another version",
                        entries.len() + 1
                    )));
                }
                None => {
                    tracing::warn!(
                        "{}: dropping an incomplete last entry after {} entries",
                        path.display(),
                        entries.len()
                    );
                    break;
                }
            }
        }
        file.set_len(at as u64).map_err(io)?;
        file.seek(SeekFrom::End(0)).map_err(io)?;
        Ok((
            Self {
                file,
                path: path.to_path_buf(),
                buffer: Vec::new(),
            },
            header,
            entries,
        ))
    }

    /// Appends `entry` (one write; see the module docs for durability).
    pub fn append(&mut self, entry: &JournalEntry) -> Result<(), JournalError> {
        self.write_frame(entry)
    }

    /// Makes everything appended so far durable.
    pub fn sync(&mut self) -> Result<(), JournalError> {
        self.file.sync_data().map_err(|source| JournalError::Io {
            path: self.path.clone(),
            source,
        })
    }

    fn write_frame<T: Serialize>(&mut self, value: &T) -> Result<(), JournalError> {
        encode_frame(value, &mut self.buffer)?;
        self.file
            .write_all(&self.buffer)
            .map_err(|source| JournalError::Io {
                path: self.path.clone(),
                source,
            })
    }
}

/// `value` as one frame in `out` (replacing its contents): length,
/// checksum, postcard.
fn encode_frame<T: Serialize>(value: &T, out: &mut Vec<u8>) -> Result<(), JournalError> {
    out.clear();
    out.extend_from_slice(&[0; 8]);
    *out = postcard::to_extend(value, std::mem::take(out))?;
    let len = (out.len() - 8) as u32;
    let crc = crc32fast::hash(&out[8..]);
    out[..4].copy_from_slice(&len.to_le_bytes());
    out[4..8].copy_from_slice(&crc.to_le_bytes());
    Ok(())
}

/// Reads frames off the front of a byte slice.
struct FrameReader<'a> {
    bytes: &'a [u8],
}

impl FrameReader<'_> {
    /// The next frame decoded, `None` at a torn end, `Some(Err)` for a bad
    /// checksum or an undecodable payload.
    fn next_frame<T: DeserializeOwned>(&mut self) -> Option<Result<T, ()>> {
        let (len, rest) = self.bytes.split_first_chunk::<4>()?;
        let (crc, rest) = rest.split_first_chunk::<4>()?;
        let len = u32::from_le_bytes(*len);
        if len > MAX_FRAME || rest.len() < len as usize {
            return None;
        }
        let (payload, rest) = rest.split_at(len as usize);
        if crc32fast::hash(payload) != u32::from_le_bytes(*crc) {
            return Some(Err(()));
        }
        self.bytes = rest;
        Some(postcard::from_bytes(payload).map_err(|_| ()))
    }

    /// Bytes of `all` read so far.
    fn consumed(&self, all: &[u8]) -> usize {
        all.len() - self.bytes.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamics::ArcParams;

    fn header() -> JournalHeader {
        JournalHeader {
            robot: 1,
            repertoire: RepertoireId(7),
            environment: Environment::default(),
            plan: vec![(Pose::new(0.0, 1.0, 0.2), 99)],
            max_steps: 20,
            session: 5,
        }
    }

    fn step(i: usize) -> JournalEntry {
        JournalEntry::Step {
            episode: 0,
            record: StepRecord {
                gait: i,
                predicted: [0.1, 0.2],
                predicted_turn: 0.25,
                observed: [0.3, 0.4],
                yaw_change: 0.5,
                arc: ArcParams::new(0.1, 0.2, 0.3),
                collided: false,
                collision_piece: None,
                pose: Pose::new(1.0, 2.0, 3.0),
                steps_used: i + 1,
                effective_distance: 4.0,
                path: vec![maze::Point::new(0.0, 0.0)],
            },
            reached_exit: false,
        }
    }

    fn path(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("colearn-journal-{name}-{}", std::process::id()))
    }

    #[test]
    fn entries_read_back_and_appending_goes_on_after_them() {
        let p = path("round-trip");
        let mut j = Journal::create(&p, &header()).unwrap();
        j.append(&step(0)).unwrap();
        j.append(&step(1)).unwrap();
        drop(j);
        let (mut j, h, entries) = Journal::open(&p).unwrap();
        assert_eq!(h, header());
        assert_eq!(entries, [step(0), step(1)]);
        j.append(&step(2)).unwrap();
        drop(j);
        assert_eq!(Journal::open(&p).unwrap().2, [step(0), step(1), step(2)]);
        std::fs::remove_file(&p).unwrap();
    }

    #[test]
    fn a_torn_tail_is_dropped_and_overwritten() {
        let p = path("torn");
        let mut j = Journal::create(&p, &header()).unwrap();
        j.append(&step(0)).unwrap();
        j.append(&step(1)).unwrap();
        drop(j);
        // The kill came in the middle of the second step's write.
        let len = std::fs::metadata(&p).unwrap().len();
        OpenOptions::new()
            .write(true)
            .open(&p)
            .unwrap()
            .set_len(len - 5)
            .unwrap();
        let (mut j, _, entries) = Journal::open(&p).unwrap();
        assert_eq!(entries, [step(0)]);
        j.append(&step(9)).unwrap();
        drop(j);
        assert_eq!(Journal::open(&p).unwrap().2, [step(0), step(9)]);
        std::fs::remove_file(&p).unwrap();
    }

    #[test]
    fn a_corrupt_entry_is_an_error_that_cuts_nothing_and_garbage_is_refused() {
        let p = path("corrupt");
        let mut j = Journal::create(&p, &header()).unwrap();
        j.append(&step(0)).unwrap();
        j.append(&step(1)).unwrap();
        drop(j);
        let mut bytes = std::fs::read(&p).unwrap();
        let last = bytes.len() - 3;
        bytes[last] ^= 0xff;
        std::fs::write(&p, &bytes).unwrap();
        assert!(matches!(
            Journal::open(&p),
            Err(JournalError::NotAJournal { .. })
        ));
        assert_eq!(std::fs::read(&p).unwrap(), bytes, "nothing was cut");
        assert_eq!(Journal::read_header(&p).unwrap(), Some(header()));
        std::fs::write(&p, b"not a journal at all").unwrap();
        assert!(matches!(
            Journal::open(&p),
            Err(JournalError::NotAJournal { .. })
        ));
        std::fs::remove_file(&p).unwrap();
        assert_eq!(Journal::read_header(&p).unwrap(), None);
    }

    #[test]
    fn only_the_same_run_is_resumed() {
        let mut other = header();
        other.session = 6;
        assert!(header().same_run(&other));
        other.max_steps = 21;
        assert!(!header().same_run(&other));
    }
}
