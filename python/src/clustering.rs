//! Clustering episodes into an adaptation system: `archive-proc cluster`'s
//! own functions (`archive_proc::cluster_report`), on an archive's SQLite
//! file or on episodes given as arrays (stored first into a fresh archive
//! by the store robots upload to), with the GIL released while it runs.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use pyo3::prelude::*;
use pyo3::types::PyDict;

use archive_proc::cluster::{ClusterOptions, OfflineInputs};
use archive_proc::cluster_report::ArchiveClustering;
use dynamics::RepertoireId;

use crate::{episodes, errors};

/// The representation named `name` ("xy" or "arc").
fn representation(name: &str) -> PyResult<dynamics::Representation> {
    match name {
        "xy" => Ok(dynamics::Representation::Displacement),
        "arc" => Ok(dynamics::Representation::Arc),
        other => Err(errors::value(format!(
            "representation {other:?}: \"xy\" or \"arc\""
        ))),
    }
}

/// Clusters the episodes of the archive `db` (an SQLite file robots
/// uploaded to, or `colearn table1`'s) over the offline directory
/// `offline` by the paper's sampler (Sec. IV-D, V-D: alpha 1, 200 sweeps,
/// seeded), saves the adaptation system to `out` and the report (with
/// Fig. 13's panel) into `report_dir` (default `OUT.report`, as `archive-proc cluster`). Returns the
/// report's numbers: `episodes`, `clusters`, and against the episodes'
/// labels if they have any `labelled`, `misclassified`, `ari`,
/// `unmatched`; `text` is the whole report, `system` the saved file.
#[pyfunction]
#[pyo3(signature = (db, offline, out, representation = "xy", seed = 1, threads = None, report_dir = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn cluster_archive<'py>(
    py: Python<'py>,
    db: PathBuf,
    offline: PathBuf,
    out: PathBuf,
    representation: &str,
    seed: u64,
    threads: Option<usize>,
    report_dir: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let options = self::options(representation, seed, threads)?;
    let report_dir =
        report_dir.unwrap_or_else(|| archive_proc::cluster_report::default_report_dir(&out));
    let clustering = py
        .detach(|| {
            archive_proc::cluster_report::cluster_archive(
                &db,
                &offline,
                &options,
                &out,
                &report_dir,
            )
        })
        .map_err(|e| errors::colearn_any(&e))?;
    report(py, &clustering, &out)
}

/// The file the archive of [`cluster_episodes`] is written to, in the
/// report's directory.
const EPISODES_DB: &str = "episodes.db";

/// Clusters `episodes`, given as arrays, as [`cluster_archive`] clusters an
/// archive's: each a dict with `gaits` (n ints), `displacements` ((n, 2)
/// dx, dy in the robot frame), `yaw_changes` (n), `arcs` ((n, 3) v, omega,
/// phi, Sec. IV-C), and optionally `collided` (n bools), `id` (1 to 32
/// hex digits), `robot`, `recorded_at_ms` and `label` (the true environment's
/// name: the report's agreement is computed over the labelled episodes).
/// They are stored, in order, into a fresh archive `REPORT_DIR/episodes.db`
/// (replaced if it exists; `archive-proc cluster` reads it again) and
/// clustered from there: the same episodes in the same order give the same
/// system as `archive-proc cluster` on the archive they came from.
#[pyfunction]
#[pyo3(signature = (episodes, offline, out, representation = "xy", seed = 1, threads = None, report_dir = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn cluster_episodes<'py>(
    py: Python<'py>,
    episodes: Vec<Bound<'py, PyDict>>,
    offline: PathBuf,
    out: PathBuf,
    representation: &str,
    seed: u64,
    threads: Option<usize>,
    report_dir: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let options = self::options(representation, seed, threads)?;
    if episodes.is_empty() {
        return Err(errors::value("no episodes to cluster"));
    }
    let inputs = py
        .detach(|| OfflineInputs::load(&offline))
        .map_err(|e| errors::colearn_any(&e))?;
    let kept = RepertoireId::of(&inputs.kept);
    let given = episodes
        .iter()
        .enumerate()
        .map(|(i, d)| episodes::read(i, d, kept, inputs.kept.len()))
        .collect::<PyResult<Vec<_>>>()?;
    let mut seen = HashSet::new();
    for (i, g) in given.iter().enumerate() {
        if !seen.insert(g.episode.id) {
            return Err(errors::value(format!(
                "episode {i}: id {} is another episode's too",
                g.episode.id
            )));
        }
    }
    let report_dir =
        report_dir.unwrap_or_else(|| archive_proc::cluster_report::default_report_dir(&out));
    let db = report_dir.join(EPISODES_DB);
    let clustering = py
        .detach(|| -> anyhow::Result<ArchiveClustering> {
            std::fs::create_dir_all(&report_dir)?;
            for suffix in ["", "-wal", "-shm"] {
                match std::fs::remove_file(beside(&db, suffix)) {
                    Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e)?,
                    _ => {}
                }
            }
            let mut archive = archive_proc::Archive::open(&db)?;
            archive.bind_repertoire(kept, inputs.kept.len() as u32)?;
            let mut labels = HashMap::new();
            for g in &given {
                archive.store(&g.episode)?;
                if let Some(name) = &g.label {
                    labels.insert(g.episode.id, name.clone());
                }
            }
            archive_proc::cluster_report::cluster_open_archive(
                &archive,
                &inputs,
                &labels,
                &options,
                &out,
                &report_dir,
            )
        })
        .map_err(|e| errors::colearn_any(&e))?;
    let dict = report(py, &clustering, &out)?;
    dict.set_item("db", db)?;
    Ok(dict)
}

/// The paper's sampler from scratch ([`ClusterOptions::fresh`]) in the
/// representation named `name`, seeded, on `threads` threads (all by
/// default).
fn options(name: &str, seed: u64, threads: Option<usize>) -> PyResult<ClusterOptions> {
    let representation = self::representation(name)?;
    if threads == Some(0) {
        return Err(errors::value("threads: at least 1"));
    }
    Ok(ClusterOptions::fresh(
        representation,
        seed,
        threads.unwrap_or_else(parallel::default_threads),
    ))
}

/// `path` with `suffix` appended to its name (an SQLite file's `-wal`).
fn beside(path: &Path, suffix: &str) -> PathBuf {
    let mut name = path.as_os_str().to_os_string();
    name.push(suffix);
    PathBuf::from(name)
}

/// The report's numbers as a dict.
fn report<'py>(
    py: Python<'py>,
    clustering: &ArchiveClustering,
    out: &Path,
) -> PyResult<Bound<'py, PyDict>> {
    let report = PyDict::new(py);
    report.set_item("text", &clustering.text)?;
    report.set_item("episodes", clustering.episodes)?;
    report.set_item("clusters", clustering.clusters)?;
    report.set_item("system", out)?;
    report.set_item("last_line", clustering.last_line())?;
    if let Some(a) = &clustering.agreement {
        report.set_item("labelled", a.labelled)?;
        report.set_item("misclassified", a.misclassified)?;
        report.set_item("ari", a.ari)?;
        report.set_item("unmatched", a.unmatched)?;
    }
    Ok(report)
}
