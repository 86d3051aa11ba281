//! The artifacts a learner is built from, loaded by the same functions the
//! processes use (each file's checksum and format are checked there): a
//! repertoire, an offline directory, an adaptation system.

use std::path::PathBuf;

use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::errors;

/// A gait repertoire (`.rep`): the gaits' indices are what the learners
/// observe and predict.
#[pyclass(module = "colearn", frozen)]
#[derive(Clone, Debug)]
pub struct Repertoire {
    pub(crate) inner: dynamics::Repertoire,
    path: PathBuf,
}

#[pymethods]
impl Repertoire {
    /// Loads the repertoire file `path` (with its measured deployment
    /// baselines, as `colearn baseline` or the offline chain leave it).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let inner = dynamics::Repertoire::load(&path).map_err(errors::colearn)?;
        Ok(Self { inner, path })
    }

    /// Gaits in the repertoire.
    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// The file it was loaded from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// Each gait's deployment baseline: its mean simulated displacement
    /// (dx, dy), metres, shape (gaits, 2). What every learner predicts
    /// before it has seen anything.
    fn baselines<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.baseline_rows(py, |b| b.displacement.to_vec())
    }

    /// Each gait's baseline arc (v, omega, phi), shape (gaits, 3).
    fn baseline_arcs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.baseline_rows(py, |b| vec![b.arc.v, b.arc.omega, b.arc.phi])
    }

    fn __repr__(&self) -> String {
        format!(
            "Repertoire({} gaits, {})",
            self.inner.len(),
            self.path.display()
        )
    }
}

impl Repertoire {
    /// `row` of every gait's baseline, as a (gaits, columns) array.
    fn baseline_rows<'py>(
        &self,
        py: Python<'py>,
        row: impl Fn(&dynamics::Baseline) -> Vec<f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self
            .inner
            .baselines()
            .map_err(errors::colearn)?
            .iter()
            .map(row)
            .collect();
        PyArray2::from_vec2(py, &rows).map_err(|e| errors::value(e.to_string()))
    }
}

/// An offline directory (`colearn offline --out DIR`): the kept repertoire,
/// the distortion basis and the prior samples, which a mixture learner and
/// the clustering need.
#[pyclass(module = "colearn", frozen)]
#[derive(Clone, Debug)]
pub struct Offline {
    pub(crate) dir: PathBuf,
    pub(crate) kept: dynamics::Repertoire,
    pub(crate) context: learner_proc::MixtureContext,
}

#[pymethods]
impl Offline {
    /// Loads the offline directory `dir` (its kept repertoire, basis and
    /// priors; each file checked).
    #[new]
    fn new(py: Python<'_>, dir: PathBuf) -> PyResult<Self> {
        let paths = dynamics::OfflinePaths::in_dir(&dir);
        let (kept, context) = py
            .detach(|| {
                let kept = dynamics::Repertoire::load(&paths.kept).map_err(|e| e.to_string())?;
                let context =
                    learner_proc::MixtureContext::load(&dir).map_err(|e| e.to_string())?;
                Ok::<_, String>((kept, context))
            })
            .map_err(|e| errors::ColearnError::new_err(format!("{}: {e}", dir.display())))?;
        Ok(Self { dir, kept, context })
    }

    /// The directory.
    #[getter]
    fn dir(&self) -> PathBuf {
        self.dir.clone()
    }

    /// The kept repertoire: the gaits every learner and system share.
    #[getter]
    fn kept(&self) -> Repertoire {
        Repertoire {
            inner: self.kept.clone(),
            path: dynamics::OfflinePaths::in_dir(&self.dir).kept,
        }
    }

    /// The distortion basis's sizes (the gaits' coordinates per output):
    /// (displacement, arc), the s_xy and s_arc of `colearn offline`.
    #[getter]
    fn basis_sizes(&self) -> (usize, usize) {
        (
            self.context.basis.displacement.size,
            self.context.basis.arc.size,
        )
    }

    /// The noise calibration factors of the priors (displacement, arc).
    #[getter]
    fn noise_calibration<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.context.noise_calibration)
    }

    fn __repr__(&self) -> String {
        format!(
            "Offline({}, {} kept gaits, s_xy={} s_arc={})",
            self.dir.display(),
            self.kept.len(),
            self.context.basis.displacement.size,
            self.context.basis.arc.size
        )
    }
}

/// An adaptation system (`.sys`): the clusters the archive found, each a
/// GP per output, which a mixture learner mixes over.
#[pyclass(module = "colearn", frozen)]
#[derive(Clone, Debug)]
pub struct AdaptationSystem {
    pub(crate) inner: dynamics::AdaptationSystem,
}

/// The name of a representation, as the command lines spell it.
pub(crate) fn representation_name(r: dynamics::Representation) -> &'static str {
    match r {
        dynamics::Representation::Displacement => "xy",
        dynamics::Representation::Arc => "arc",
    }
}

#[pymethods]
impl AdaptationSystem {
    /// Loads the system file `path`.
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        let inner: dynamics::AdaptationSystem =
            dynamics::artifact::load(&path).map_err(errors::colearn)?;
        Ok(Self { inner })
    }

    /// Its version (increases with every clustering of one archive).
    #[getter]
    fn version(&self) -> u64 {
        self.inner.version
    }

    /// "xy" (displacements) or "arc" (arcs).
    #[getter]
    fn representation(&self) -> &'static str {
        representation_name(self.inner.representation)
    }

    /// The CRP concentration alpha (Eq. 13, 53).
    #[getter]
    fn alpha(&self) -> f64 {
        self.inner.alpha
    }

    /// Clusters in it.
    #[getter]
    fn clusters(&self) -> usize {
        self.inner.clusters.len()
    }

    /// Episodes in each cluster (n_j of Eq. 53).
    fn cluster_episodes<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        let n: Vec<u32> = self.inner.clusters.iter().map(|c| c.episodes).collect();
        PyArray1::from_slice(py, &n)
    }

    /// Episodes clustered.
    #[getter]
    fn episodes(&self) -> usize {
        self.inner.assignment.len()
    }

    /// Log posterior of the configuration (Eq. 16).
    #[getter]
    fn log_posterior(&self) -> f64 {
        self.inner.log_posterior
    }

    /// Each clustered episode's id (hex, as `archive-proc export` writes
    /// it) and cluster index.
    fn assignment(&self) -> Vec<(String, u32)> {
        self.inner
            .assignment
            .iter()
            .map(|(id, c)| (id.to_string(), *c))
            .collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "AdaptationSystem(v{}, {}, {} clusters over {} episodes)",
            self.inner.version,
            representation_name(self.inner.representation),
            self.inner.clusters.len(),
            self.inner.assignment.len()
        )
    }
}
