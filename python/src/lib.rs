//! colearn from Python: the extension module `colearn._colearn`, which the
//! pure-Python package `colearn` (beside this crate) re-exports.
//!
//! It exposes the same code the processes run, not a copy: the artifacts
//! (a repertoire, an offline directory, an adaptation system), the
//! learners ([`learners`]: RTE and the mixtures, as `learner-proc` runs
//! them), the clustering of an archive or of episodes given as arrays
//! ([`clustering`], as `archive-proc cluster`), and the GP library's regression ([`regression`]). Arrays go
//! in and out as numpy arrays; every Rust error is a Python exception
//! carrying its message ([`errors`]), never a panic across the boundary;
//! long calls release the GIL.
//!
//! It knows the libraries it binds and Python; it must not know the
//! processes' IPC, the supervisor or the fleet.

mod artifacts;
mod clustering;
mod episodes;
mod errors;
mod learners;
mod regression;

use pyo3::prelude::*;

/// The module `colearn._colearn`.
#[pymodule]
fn _colearn(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("ColearnError", m.py().get_type::<errors::ColearnError>())?;
    m.add_class::<artifacts::Repertoire>()?;
    m.add_class::<artifacts::Offline>()?;
    m.add_class::<artifacts::AdaptationSystem>()?;
    m.add_class::<learners::Rte>()?;
    m.add_class::<learners::MixtureLearner>()?;
    m.add_class::<regression::GpRegression>()?;
    m.add_function(wrap_pyfunction!(clustering::cluster_archive, m)?)?;
    m.add_function(wrap_pyfunction!(clustering::cluster_episodes, m)?)?;
    Ok(())
}
