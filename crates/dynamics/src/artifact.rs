//! The file format of every artifact colearn writes (repertoire, distortion
//! basis, prior samples, adaptation systems, ...).
//!
//! Layout (all integers little-endian):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic: `CLRN` + a 4-byte tag naming the kind ([`ArtifactKind`]) |
//! | 8 | 4 | format version of that kind's payload (u32) |
//! | 12 | 8 | payload length in bytes (u64) |
//! | 20 | 4 | CRC-32 (IEEE) of the payload (u32) |
//! | 24 | n | payload: the value in postcard encoding |
//!
//! [`save`] writes atomically: into a temporary file beside the target,
//! synced, then renamed over it, so a reader sees the old file or the new one,
//! never half of one. [`load`] checks, in order, the magic, the kind, the
//! version, the length, the checksum, the decoding and the type's own
//! invariants ([`Artifact::validate`]), and reports the first failure as an
//! [`ArtifactError`] naming the file.

use serde::Serialize;
use serde::de::DeserializeOwned;
use std::fmt;
use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use thiserror::Error;

/// First four bytes of every artifact.
pub const ARTIFACT_SIGNATURE: [u8; 4] = *b"CLRN";
/// Bytes before the payload.
pub const HEADER_LEN: usize = 24;

/// The kinds of artifact. The tag after [`ARTIFACT_SIGNATURE`] in the magic
/// names the kind, so loading one kind as another fails clearly.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ArtifactKind {
    /// The MAP-Elites repertoire with baseline outcomes.
    Repertoire,
    /// The distortion basis (SVD/PCA coordinates of each gait).
    DistortionBasis,
    /// Every gait's outcomes in the basis environments (Sec. V-C).
    DistortionData,
    /// Prior samples of GP parameters.
    PriorSamples,
    /// An adaptation system (the clusters and their GP parameters).
    AdaptationSystem,
    /// A MAP-Elites run's checkpoint (settings, progress, archive so far).
    MapElitesCheckpoint,
    /// The records of a run's maze episodes.
    EpisodeRecords,
    /// One episode a robot keeps until the archive has stored it.
    Episode,
}

impl ArtifactKind {
    /// Every kind.
    pub const ALL: [Self; 8] = [
        Self::Repertoire,
        Self::DistortionBasis,
        Self::DistortionData,
        Self::PriorSamples,
        Self::AdaptationSystem,
        Self::MapElitesCheckpoint,
        Self::EpisodeRecords,
        Self::Episode,
    ];

    /// The 4-byte tag after the signature.
    pub const fn tag(self) -> [u8; 4] {
        match self {
            Self::Repertoire => *b"REPT",
            Self::DistortionBasis => *b"BASE",
            Self::DistortionData => *b"DIST",
            Self::PriorSamples => *b"PRIO",
            Self::AdaptationSystem => *b"ADAP",
            Self::MapElitesCheckpoint => *b"MECK",
            Self::EpisodeRecords => *b"EPRC",
            Self::Episode => *b"EPIS",
        }
    }

    /// The full 8-byte magic.
    pub const fn magic(self) -> [u8; 8] {
        let t = self.tag();
        let s = ARTIFACT_SIGNATURE;
        [s[0], s[1], s[2], s[3], t[0], t[1], t[2], t[3]]
    }

    /// The kind with this tag.
    pub fn from_tag(tag: [u8; 4]) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.tag() == tag)
    }

    /// A readable name.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Repertoire => "repertoire",
            Self::DistortionBasis => "distortion basis",
            Self::DistortionData => "distortion data",
            Self::PriorSamples => "prior samples",
            Self::AdaptationSystem => "adaptation system",
            Self::MapElitesCheckpoint => "MAP-Elites checkpoint",
            Self::EpisodeRecords => "episode records",
            Self::Episode => "episode",
        }
    }
}

impl fmt::Display for ArtifactKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A value that is stored as an artifact file.
pub trait Artifact: Serialize + DeserializeOwned {
    /// Its kind.
    const KIND: ArtifactKind;
    /// The version of its payload layout; bump it whenever the serialized form
    /// changes, so old files are refused rather than misread.
    const FORMAT_VERSION: u32;

    /// Checks invariants after decoding; an error becomes
    /// [`ArtifactError::Invalid`]. The default accepts everything.
    fn validate(&self) -> Result<(), String> {
        Ok(())
    }
}

/// A 64-bit content digest of `value`: FNV-1a of its postcard encoding, the
/// same on every machine for the same value bit for bit. Artifacts record the
/// digests of the artifacts they were made from, so a stale input is caught.
pub fn content_id<A: Serialize>(value: &A) -> u64 {
    // Encoding plain data into a Vec cannot fail; should it ever, an empty
    // encoding still gives a deterministic (if shared) id.
    let bytes = postcard::to_allocvec(value).unwrap_or_default();
    fnv1a64(&bytes)
}

/// 64-bit FNV-1a.
pub(crate) fn fnv1a64(bytes: &[u8]) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    bytes
        .iter()
        .fold(OFFSET, |h, &b| (h ^ u64::from(b)).wrapping_mul(PRIME))
}

/// The header of an artifact file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ArtifactHeader {
    /// Its kind, `None` for a tag this build does not know.
    pub kind: Option<ArtifactKind>,
    /// The kind tag as stored.
    pub tag: [u8; 4],
    /// Its payload's format version.
    pub format_version: u32,
    /// Declared payload length in bytes.
    pub payload_len: u64,
    /// Declared CRC-32 of the payload.
    pub checksum: u32,
}

/// Bytes shown as text where printable, else as `\xNN`.
fn show_bytes(bytes: &[u8]) -> String {
    bytes
        .iter()
        .flat_map(|b| std::ascii::escape_default(*b))
        .map(char::from)
        .collect()
}

/// Why an artifact could not be saved or loaded. Every variant names the file.
#[derive(Debug, Error)]
pub enum ArtifactError {
    /// Reading, writing or renaming failed.
    #[error("{}: {action}: {source}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// What was being done.
        action: &'static str,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file does not start with the artifact signature.
    #[error("{}: not a colearn artifact (starts with \"{}\")", file.display(), show_bytes(found))]
    NotAnArtifact {
        /// The file.
        file: PathBuf,
        /// Its first bytes.
        found: Vec<u8>,
    },
    /// The file is shorter than its header says it should be.
    #[error("{}: truncated: {found} bytes, expected {expected}", file.display())]
    Truncated {
        /// The file.
        file: PathBuf,
        /// Its length.
        found: u64,
        /// The length the header requires (or the header length itself).
        expected: u64,
    },
    /// The file is longer than its header says.
    #[error("{}: {found} bytes, but the header declares {expected}: trailing data", file.display())]
    TrailingBytes {
        /// The file.
        file: PathBuf,
        /// Its length.
        found: u64,
        /// The length the header declares.
        expected: u64,
    },
    /// The file holds another kind of artifact.
    #[error("{}: holds a {found}, expected a {expected}", file.display())]
    WrongKind {
        /// The file.
        file: PathBuf,
        /// The kind asked for.
        expected: ArtifactKind,
        /// The kind found.
        found: ArtifactKind,
    },
    /// The kind tag is not one this build knows.
    #[error("{}: unknown artifact kind \"{}\", expected a {expected}", file.display(), show_bytes(tag))]
    UnknownKind {
        /// The file.
        file: PathBuf,
        /// The kind asked for.
        expected: ArtifactKind,
        /// The tag found.
        tag: [u8; 4],
    },
    /// The payload's format version is not the one this build reads.
    #[error(
        "{}: {kind} format version {found}, this build reads version {supported}",
        file.display()
    )]
    UnsupportedVersion {
        /// The file.
        file: PathBuf,
        /// Its kind.
        kind: ArtifactKind,
        /// The version found.
        found: u32,
        /// The version supported.
        supported: u32,
    },
    /// The payload does not match its checksum: the file is corrupted.
    #[error(
        "{}: corrupted: payload checksum {computed:08x}, header says {stored:08x}",
        file.display()
    )]
    ChecksumMismatch {
        /// The file.
        file: PathBuf,
        /// The checksum in the header.
        stored: u32,
        /// The checksum of the payload read.
        computed: u32,
    },
    /// The payload passed its checksum but does not decode as the type.
    #[error("{}: {kind} payload does not decode: {source}", file.display())]
    Decode {
        /// The file.
        file: PathBuf,
        /// Its kind.
        kind: ArtifactKind,
        /// The decoder's error.
        source: postcard::Error,
    },
    /// The value could not be encoded.
    #[error("{}: cannot encode the {kind}: {source}", file.display())]
    Encode {
        /// The file.
        file: PathBuf,
        /// Its kind.
        kind: ArtifactKind,
        /// The encoder's error.
        source: postcard::Error,
    },
    /// The payload decoded but breaks the type's invariants.
    #[error("{}: invalid {kind}: {reason}", file.display())]
    Invalid {
        /// The file.
        file: PathBuf,
        /// Its kind.
        kind: ArtifactKind,
        /// What is wrong.
        reason: String,
    },
}

/// Encodes `value` as the bytes of an artifact file. `file` only names the
/// destination in errors.
pub fn encode<A: Artifact>(value: &A, file: &Path) -> Result<Vec<u8>, ArtifactError> {
    let payload = postcard::to_allocvec(value).map_err(|source| ArtifactError::Encode {
        file: file.to_path_buf(),
        kind: A::KIND,
        source,
    })?;
    let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
    bytes.extend_from_slice(&A::KIND.magic());
    bytes.extend_from_slice(&A::FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    bytes.extend_from_slice(&payload);
    Ok(bytes)
}

/// Reads the header of artifact bytes, checking only the signature and the
/// length of the header itself.
pub fn decode_header(bytes: &[u8], file: &Path) -> Result<ArtifactHeader, ArtifactError> {
    let file = || file.to_path_buf();
    let signature_seen = bytes.len().min(ARTIFACT_SIGNATURE.len());
    if bytes[..signature_seen] != ARTIFACT_SIGNATURE[..signature_seen] {
        return Err(ArtifactError::NotAnArtifact {
            file: file(),
            found: bytes[..bytes.len().min(8)].to_vec(),
        });
    }
    if bytes.len() < HEADER_LEN {
        return Err(ArtifactError::Truncated {
            file: file(),
            found: bytes.len() as u64,
            expected: HEADER_LEN as u64,
        });
    }
    let field = |range: std::ops::Range<usize>| &bytes[range];
    let mut tag = [0u8; 4];
    tag.copy_from_slice(field(4..8));
    let mut u32_bytes = [0u8; 4];
    let mut u64_bytes = [0u8; 8];
    u32_bytes.copy_from_slice(field(8..12));
    let format_version = u32::from_le_bytes(u32_bytes);
    u64_bytes.copy_from_slice(field(12..20));
    let payload_len = u64::from_le_bytes(u64_bytes);
    u32_bytes.copy_from_slice(field(20..24));
    let checksum = u32::from_le_bytes(u32_bytes);
    Ok(ArtifactHeader {
        kind: ArtifactKind::from_tag(tag),
        tag,
        format_version,
        payload_len,
        checksum,
    })
}

/// Decodes artifact bytes as an `A`. `file` names the source in errors.
pub fn decode<A: Artifact>(bytes: &[u8], file: &Path) -> Result<A, ArtifactError> {
    let header = decode_header(bytes, file)?;
    let file = || file.to_path_buf();
    match header.kind {
        Some(kind) if kind == A::KIND => {}
        Some(found) => {
            return Err(ArtifactError::WrongKind {
                file: file(),
                expected: A::KIND,
                found,
            });
        }
        None => {
            return Err(ArtifactError::UnknownKind {
                file: file(),
                expected: A::KIND,
                tag: header.tag,
            });
        }
    }
    if header.format_version != A::FORMAT_VERSION {
        return Err(ArtifactError::UnsupportedVersion {
            file: file(),
            kind: A::KIND,
            found: header.format_version,
            supported: A::FORMAT_VERSION,
        });
    }
    let found = bytes.len() as u64;
    let expected = (HEADER_LEN as u64).saturating_add(header.payload_len);
    if found < expected {
        return Err(ArtifactError::Truncated {
            file: file(),
            found,
            expected,
        });
    }
    if found > expected {
        return Err(ArtifactError::TrailingBytes {
            file: file(),
            found,
            expected,
        });
    }
    let payload = &bytes[HEADER_LEN..];
    let computed = crc32fast::hash(payload);
    if computed != header.checksum {
        return Err(ArtifactError::ChecksumMismatch {
            file: file(),
            stored: header.checksum,
            computed,
        });
    }
    let decode_error = |source| ArtifactError::Decode {
        file: file(),
        kind: A::KIND,
        source,
    };
    let (value, rest) = postcard::take_from_bytes::<A>(payload).map_err(decode_error)?;
    if !rest.is_empty() {
        return Err(ArtifactError::Invalid {
            file: file(),
            kind: A::KIND,
            reason: format!("{} bytes left over after the payload", rest.len()),
        });
    }
    value.validate().map_err(|reason| ArtifactError::Invalid {
        file: file(),
        kind: A::KIND,
        reason,
    })?;
    Ok(value)
}

/// Distinguishes temporary files of concurrent saves in one process.
static SAVE_COUNTER: AtomicU64 = AtomicU64::new(0);

/// The temporary file [`save`] writes `name` through, for process `pid`'s
/// `n`-th save: `.NAME.tmp-PID-N`, beside it.
fn temporary_name(name: &str, pid: u32, n: u64) -> String {
    format!(".{name}.tmp-{pid}-{n}")
}

/// The pid of the process that wrote the temporary file `file_name`, if it
/// is one of [`save`]'s.
fn temporary_owner(file_name: &str) -> Option<u32> {
    let (_, tail) = file_name.strip_prefix('.')?.rsplit_once(".tmp-")?;
    let (pid, n) = tail.split_once('-')?;
    n.parse::<u64>().ok()?;
    pid.parse().ok()
}

/// Removes from `dir` the temporary files of saves whose process is gone
/// (killed between writing and renaming: the artifact itself was never
/// replaced, so nothing is lost with them). Only on Linux, where a pid's
/// liveness is `/proc/PID`; elsewhere nothing is removed. Returns how many
/// went.
pub fn remove_stale_temporaries(dir: &Path) -> std::io::Result<usize> {
    if !cfg!(target_os = "linux") {
        return Ok(0);
    }
    let mut removed = 0;
    for entry in fs::read_dir(dir)? {
        let entry = entry?;
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(temporary_owner) else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            match fs::remove_file(entry.path()) {
                Ok(()) => removed += 1,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(e),
            }
        }
    }
    Ok(removed)
}

/// Writes `value` to `path` atomically (temporary file beside it, synced,
/// renamed over it). The parent directory must exist.
pub fn save<A: Artifact>(value: &A, path: impl AsRef<Path>) -> Result<(), ArtifactError> {
    let path = path.as_ref();
    let bytes = encode(value, path)?;
    let io_error = |action: &'static str| {
        move |source| ArtifactError::Io {
            file: path.to_path_buf(),
            action,
            source,
        }
    };
    let name = path
        .file_name()
        .ok_or_else(|| {
            io_error("not a file path")(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "the path has no file name",
            ))
        })?
        .to_string_lossy();
    let temporary = path.with_file_name(temporary_name(
        &name,
        std::process::id(),
        SAVE_COUNTER.fetch_add(1, Ordering::Relaxed),
    ));
    let write = || -> Result<(), ArtifactError> {
        let mut file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temporary)
            .map_err(io_error("cannot create a temporary file"))?;
        file.write_all(&bytes).map_err(io_error("cannot write"))?;
        file.sync_all().map_err(io_error("cannot sync"))?;
        fs::rename(&temporary, path).map_err(io_error("cannot rename the temporary file"))
    };
    if let Err(error) = write() {
        // Best effort: the temporary file may not exist.
        let _ = fs::remove_file(&temporary);
        return Err(error);
    }
    // Make the rename durable; not every platform can sync a directory.
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty())
        && let Ok(dir) = File::open(parent)
    {
        let _ = dir.sync_all();
    }
    Ok(())
}

/// Reads an `A` from `path`, checking everything the module documentation
/// lists.
pub fn load<A: Artifact>(path: impl AsRef<Path>) -> Result<A, ArtifactError> {
    let path = path.as_ref();
    let bytes = fs::read(path).map_err(|source| ArtifactError::Io {
        file: path.to_path_buf(),
        action: "cannot read",
        source,
    })?;
    decode(&bytes, path)
}

/// Reads only the header of the artifact at `path` (for tools that list
/// artifacts); the payload is not checked.
pub fn inspect(path: impl AsRef<Path>) -> Result<ArtifactHeader, ArtifactError> {
    let path = path.as_ref();
    let io_error = |source| ArtifactError::Io {
        file: path.to_path_buf(),
        action: "cannot read",
        source,
    };
    let mut header = Vec::with_capacity(HEADER_LEN);
    std::io::Read::read_to_end(
        &mut std::io::Read::take(File::open(path).map_err(io_error)?, HEADER_LEN as u64),
        &mut header,
    )
    .map_err(io_error)?;
    decode_header(&header, path)
}
