//! Clustering an archive into an adaptation system: `archive-proc
//! cluster`'s own function (`archive_proc::cluster_report::cluster_archive`),
//! with the GIL released while it runs.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors;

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
    let representation = self::representation(representation)?;
    if threads == Some(0) {
        return Err(errors::value("threads: at least 1"));
    }
    let options = archive_proc::cluster::ClusterOptions::fresh(
        representation,
        seed,
        threads.unwrap_or_else(parallel::default_threads),
    );
    // As `archive-proc cluster`: OUT.report.
    let report_dir = report_dir.unwrap_or_else(|| {
        let mut name = out.as_os_str().to_os_string();
        name.push(".report");
        PathBuf::from(name)
    });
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
    let report = PyDict::new(py);
    report.set_item("text", &clustering.text)?;
    report.set_item("episodes", clustering.episodes)?;
    report.set_item("clusters", clustering.clusters)?;
    report.set_item("system", &out)?;
    report.set_item("last_line", clustering.last_line())?;
    if let Some(a) = &clustering.agreement {
        report.set_item("labelled", a.labelled)?;
        report.set_item("misclassified", a.misclassified)?;
        report.set_item("ari", a.ari)?;
        report.set_item("unmatched", a.unmatched)?;
    }
    Ok(report)
}
