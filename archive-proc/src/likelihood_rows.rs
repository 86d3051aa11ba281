//! The likelihood table's rows, persisted beside the systems (issue 29): an
//! episode's row (its log likelihood under every prior sample, Eq. 42)
//! depends only on the episode and the offline inputs, so a serving archive
//! computes it once, appends it here, and a restarted one reads it back
//! instead of recomputing the whole table.
//!
//! The file is a header (magic, format version, the representation and the
//! offline inputs' ids, the sample count) followed by fixed-size records (the
//! episode id, big-endian, then the row's f64s, little-endian). A file of
//! other inputs is replaced; a torn last record (a crash mid-append) is cut
//! off with a warning; neither loses anything but recomputation.

use std::collections::HashMap;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use dynamics::{EpisodeId, Representation, SystemInputs};

const MAGIC: &[u8; 8] = b"CLRNROWS";
const FORMAT: u32 = 1;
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
    rows: HashMap<EpisodeId, Vec<f64>>,
    file: BufWriter<File>,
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
        let record = 16 + 8 * samples;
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
                    let row: Vec<f64> = r[16..]
                        .chunks_exact(8)
                        .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
                        .collect();
                    if row.iter().all(|v| v.is_finite()) {
                        rows.insert(id, row);
                    }
                }
                keep = (HEADER + whole * record) as u64;
            } else if !bytes.is_empty() {
                tracing::info!(file = %path.display(), "likelihood rows of other offline inputs; starting them afresh");
            }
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
        } else {
            file.set_len(keep).map_err(err)?;
        }
        let mut file = BufWriter::new(file);
        use std::io::Seek;
        file.seek(std::io::SeekFrom::End(0)).map_err(err)?;
        Ok(Self {
            path: path.to_path_buf(),
            samples,
            rows,
            file,
        })
    }

    /// Takes episode `id`'s row out of the loaded ones, if it was there.
    pub fn take(&mut self, id: EpisodeId) -> Option<Vec<f64>> {
        self.rows.remove(&id)
    }

    /// Rows loaded and not taken yet.
    pub fn loaded(&self) -> usize {
        self.rows.len()
    }

    /// Appends rows and flushes them to the file (not synced: a lost row
    /// costs its recomputation, nothing else).
    pub fn append<'r>(
        &mut self,
        rows: impl IntoIterator<Item = (EpisodeId, &'r [f64])>,
    ) -> anyhow::Result<()> {
        let err = |e: std::io::Error| anyhow::anyhow!("{}: {e}", self.path.display());
        for (id, row) in rows {
            anyhow::ensure!(row.len() == self.samples, "a row of {} values", row.len());
            self.file.write_all(&id.to_be_bytes()).map_err(err)?;
            for v in row {
                self.file.write_all(&v.to_le_bytes()).map_err(err)?;
            }
        }
        self.file.flush().map_err(err)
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
            rows.append([(a, &[-1.5, -2.5][..]), (b, &[-3.0, -4.0][..])])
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
        assert_eq!(rows.take(b), Some(vec![-3.0, -4.0]));
        rows.append([(EpisodeId::new(1, 0, 3), &[0.5, 0.25][..])])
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
