//! The likelihood table's rows, persisted beside the systems (issue 29): an
//! episode's row (its log likelihood under every prior sample, Eq. 42)
//! depends only on the episode and the offline inputs, so a serving archive
//! computes it once, appends it here, and a restarted one reads it back
//! instead of recomputing the whole table.
//!
//! The file is a header (magic, format version, the representation and the
//! offline inputs' ids, the sample count) followed by fixed-size records (the
//! episode id, big-endian, the episode's content digest, then the row's
//! f64s, little-endian). A row is reused only for an episode of the same id
//! *and* content (an archive rebuilt under the same systems directory may
//! reuse ids). A file of other inputs is replaced; a torn last record (a
//! crash mid-append) is cut off with a warning; a failed append is cut back
//! to the last whole record; none loses anything but recomputation.

use std::collections::HashMap;
use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use dynamics::{EpisodeId, Representation, SystemInputs};

const MAGIC: &[u8; 8] = b"CLRNROWS";
const FORMAT: u32 = 2;
const HEADER: usize = 8 + 4 + 4 + 3 * 8 + 4;

/// The rows file of a systems directory for `representation`.
pub fn rows_file(systems_dir: &Path, representation: Representation) -> PathBuf {
    systems_dir.join(format!("likelihoods-{}.rows", representation.short_name()))
}

/// The persisted rows, loaded, and the file appended to.
#[derive(Debug)]
pub struct LikelihoodRows {
    path: PathBuf,
    samples: usize,
    rows: HashMap<EpisodeId, (u64, Vec<f64>)>,
    file: File,
    /// Bytes of whole records (and the header) in the file.
    len: u64,
}

/// An episode's content digest: what a persisted row is checked against.
pub fn digest(episode: &dynamics::Episode) -> u64 {
    dynamics::content_id(episode)
}

fn header(representation: Representation, inputs: &SystemInputs, samples: usize) -> Vec<u8> {
    let mut h = Vec::with_capacity(HEADER);
    h.extend_from_slice(MAGIC);
    h.extend_from_slice(&FORMAT.to_le_bytes());
    h.extend_from_slice(&u32::from(representation == Representation::Arc).to_le_bytes());
    h.extend_from_slice(&inputs.kept_repertoire.0.to_le_bytes());
    h.extend_from_slice(&inputs.basis.to_le_bytes());
    h.extend_from_slice(&inputs.priors.to_le_bytes());
    h.extend_from_slice(&(samples as u32).to_le_bytes());
    h
}

impl LikelihoodRows {
    /// Opens (or makes) `path` for rows of `representation` over `inputs`'
    /// `samples` samples: the rows it holds are loaded if its header
    /// matches, otherwise it is started afresh.
    pub fn open(
        path: &Path,
        representation: Representation,
        inputs: &SystemInputs,
        samples: usize,
    ) -> anyhow::Result<Self> {
        let want = header(representation, inputs, samples);
        let record = 16 + 8 + 8 * samples;
        let mut rows = HashMap::new();
        let mut keep = 0u64;
        if let Ok(mut f) = File::open(path) {
            let mut bytes = Vec::new();
            f.read_to_end(&mut bytes)
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
            if bytes.len() >= HEADER && bytes[..HEADER] == want[..] {
                let body = &bytes[HEADER..];
                let whole = body.len() / record;
                if body.len() % record != 0 {
                    tracing::warn!(file = %path.display(), "a torn last likelihood row was cut off");
                }
                for r in body.chunks_exact(record).take(whole) {
                    let id = EpisodeId::from_be_bytes(r[..16].try_into().expect("16 bytes"));
                    let content = u64::from_le_bytes(r[16..24].try_into().expect("8 bytes"));
                    let row: Vec<f64> = r[24..]
                        .chunks_exact(8)
                        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
                        .collect();
                    if row.iter().all(|v| v.is_finite()) {
                        rows.insert(id, (content, row));
                    }
                }
                keep = (HEADER + whole * record) as u64;
            } else if !bytes.is_empty() {
                tracing::info!(file = %path.display(), "likelihood rows of other offline inputs; starting them afresh");
            }
        }
        // A new systems directory (a seed archive clustered before its
        // archive first serves) is made here.
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))?;
        }
        let file = OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(false)
            .open(path)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let err = |e: std::io::Error| anyhow::anyhow!("{}: {e}", path.display());
        if keep == 0 {
            file.set_len(0).map_err(err)?;
            (&file).write_all(&want).map_err(err)?;
            keep = want.len() as u64;
        } else {
            file.set_len(keep).map_err(err)?;
        }
        Ok(Self {
            path: path.to_path_buf(),
            samples,
            rows,
            file,
            len: keep,
        })
    }

    /// Episode `id`'s row, if one was loaded for the same content.
    pub fn get(&self, id: EpisodeId, content: u64) -> Option<&[f64]> {
        self.rows
            .get(&id)
            .filter(|(c, _)| *c == content)
            .map(|(_, r)| r.as_slice())
    }

    /// Forgets the loaded rows of `ids` (they are in the table now).
    pub fn forget(&mut self, ids: impl IntoIterator<Item = EpisodeId>) {
        for id in ids {
            self.rows.remove(&id);
        }
    }

    /// Rows loaded and not taken yet.
    pub fn loaded(&self) -> usize {
        self.rows.len()
    }

    /// Appends rows (episode id, content digest, row) to the file in one
    /// write (not synced: a lost row costs its recomputation, nothing
    /// else); a failed write is cut back to the last whole record.
    pub fn append<'r>(
        &mut self,
        rows: impl IntoIterator<Item = (EpisodeId, u64, &'r [f64])>,
    ) -> anyhow::Result<()> {
        let mut batch = Vec::new();
        for (id, content, row) in rows {
            anyhow::ensure!(row.len() == self.samples, "a row of {} values", row.len());
            batch.extend_from_slice(&id.to_be_bytes());
            batch.extend_from_slice(&content.to_le_bytes());
            for v in row {
                batch.extend_from_slice(&v.to_le_bytes());
            }
        }
        let written = (&self.file)
            .seek(SeekFrom::Start(self.len))
            .and_then(|_| (&self.file).write_all(&batch));
        match written {
            Ok(()) => {
                self.len += batch.len() as u64;
                Ok(())
            }
            Err(e) => {
                let _ = self.file.set_len(self.len);
                Err(anyhow::anyhow!("{}: {e}", self.path.display()))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamics::RepertoireId;

    fn inputs(priors: u64) -> SystemInputs {
        SystemInputs {
            kept_repertoire: RepertoireId(1),
            basis: 2,
            priors,
        }
    }

    #[test]
    fn rows_come_back_after_a_restart_and_not_for_other_inputs() {
        let dir = std::env::temp_dir().join(format!("rows-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = rows_file(&dir, Representation::Displacement);
        let _ = std::fs::remove_file(&path);
        let (a, b) = (EpisodeId::new(1, 0, 1), EpisodeId::new(1, 0, 2));
        {
            let mut rows =
                LikelihoodRows::open(&path, Representation::Displacement, &inputs(3), 2).unwrap();
            rows.append([(a, 11, &[-1.5, -2.5][..]), (b, 12, &[-3.0, -4.0][..])])
                .unwrap();
        }
        // A torn record after them.
        OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap()
            .write_all(&[7; 20])
            .unwrap();
        let mut rows =
            LikelihoodRows::open(&path, Representation::Displacement, &inputs(3), 2).unwrap();
        assert_eq!(rows.loaded(), 2);
        assert_eq!(rows.get(b, 12), Some(&[-3.0, -4.0][..]));
        // The same id with other content: not this row.
        assert_eq!(rows.get(b, 13), None);
        rows.forget([b]);
        assert_eq!(rows.get(b, 12), None);
        rows.append([(EpisodeId::new(1, 0, 3), 14, &[0.5, 0.25][..])])
            .unwrap();
        drop(rows);
        let rows =
            LikelihoodRows::open(&path, Representation::Displacement, &inputs(3), 2).unwrap();
        assert_eq!(
            rows.loaded(),
            3,
            "the torn record was cut, the new one kept"
        );
        // Other priors: nothing reused, the file restarted.
        let rows =
            LikelihoodRows::open(&path, Representation::Displacement, &inputs(4), 2).unwrap();
        assert_eq!(rows.loaded(), 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
