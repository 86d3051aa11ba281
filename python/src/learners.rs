//! The online learners, built by `learner_proc::Model` exactly as the
//! learner process builds them, fed the interactions it would be fed
//! (`learner_proc::Interaction::with_arc`, as `LearnerNode` makes them).

use std::sync::Mutex;

use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;

use learner_proc::{Learner, Model, PredictionTable};

use crate::artifacts::{AdaptationSystem, Offline, Repertoire, representation_name};
use crate::errors;

/// The default episode capacity: the simulator's default step budget.
const DEFAULT_CAPACITY: usize = 100;

/// A learner behind a lock: Python may call it from any thread.
struct Shared {
    learner: Mutex<Box<dyn Learner + Send>>,
    gaits: usize,
}

impl std::fmt::Debug for Shared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shared")
            .field("gaits", &self.gaits)
            .finish_non_exhaustive()
    }
}

impl Shared {
    fn new(learner: Box<dyn Learner + Send>) -> Self {
        let gaits = learner.predictions().len();
        Self {
            learner: Mutex::new(learner),
            gaits,
        }
    }

    fn with<T>(&self, f: impl FnOnce(&mut Box<dyn Learner + Send>) -> PyResult<T>) -> PyResult<T> {
        let mut learner = self
            .learner
            .lock()
            .map_err(|_| errors::ColearnError::new_err("the learner failed in another thread"))?;
        f(&mut learner)
    }

    fn observe(&self, gait: i64, dx: f64, dy: f64, arc: Option<(f64, f64, f64)>) -> PyResult<()> {
        let gait = usize::try_from(gait)
            .ok()
            .filter(|&g| g < self.gaits)
            .ok_or_else(|| {
                errors::value(format!(
                    "unknown gait {gait}: the repertoire has {}",
                    self.gaits
                ))
            })?;
        let interaction = match arc {
            Some((v, omega, phi)) => learner_proc::Interaction::with_arc(
                gait,
                [dx, dy],
                dynamics::ArcParams::new(v, omega, phi),
            ),
            None => learner_proc::Interaction::displacement_only(gait, [dx, dy]),
        };
        self.with(|l| l.observe(&interaction).map_err(errors::learn))
    }

    fn reset(&self) -> PyResult<()> {
        self.with(|l| {
            l.reset();
            Ok(())
        })
    }

    fn observations(&self) -> PyResult<usize> {
        self.with(|l| Ok(l.observations()))
    }

    fn table<T>(&self, f: impl FnOnce(&PredictionTable) -> T) -> PyResult<T> {
        self.with(|l| Ok(f(l.predictions())))
    }
}

/// (gaits, 2) of `rows`, in one allocation handed to numpy.
fn matrix<'py>(py: Python<'py>, rows: &[[f64; 2]]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    let array = numpy::ndarray::Array2::from_shape_vec((rows.len(), 2), flat)
        .map_err(|e| errors::value(e.to_string()))?;
    Ok(array.into_pyarray(py))
}

type Predictions<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>);

fn predictions<'py>(py: Python<'py>, shared: &Shared) -> PyResult<Predictions<'py>> {
    let (mean, variance) = shared.table(|t| (t.mean.clone(), t.variance.clone()))?;
    Ok((matrix(py, &mean)?, matrix(py, &variance)?))
}

/// RTE (Sec. III-A), the baseline: one GP per output over the gaits'
/// simulated displacements, prior mean the simulated outcome, Matern 1/2
/// with signal variance 4 (the learner process's `--model rte`).
#[pyclass(module = "colearn", frozen)]
#[derive(Debug)]
pub struct Rte {
    shared: Shared,
}

#[pymethods]
impl Rte {
    /// RTE over `repertoire` for episodes of at most `capacity`
    /// interactions.
    #[new]
    #[pyo3(signature = (repertoire, capacity = DEFAULT_CAPACITY))]
    fn new(repertoire: &Repertoire, capacity: usize) -> PyResult<Self> {
        let learner = Model::Rte
            .learner(&repertoire.inner, capacity)
            .map_err(errors::learn)?;
        Ok(Self {
            shared: Shared::new(learner),
        })
    }

    /// Learns that gait `gait` moved the robot by (`dx`, `dy`) metres
    /// (robot frame); `arc` = (v, omega, phi) when it was measured (RTE
    /// does not need it). Raises ValueError for an unknown gait, a
    /// non-finite value or a full episode.
    #[pyo3(signature = (gait, dx, dy, arc = None))]
    fn observe(&self, gait: i64, dx: f64, dy: f64, arc: Option<(f64, f64, f64)>) -> PyResult<()> {
        self.shared.observe(gait, dx, dy, arc)
    }

    /// The predictions for every gait: (mean, variance), each of shape
    /// (gaits, 2), of (dx, dy); the variance is the model's, without the
    /// execution noise.
    fn predict<'py>(&self, py: Python<'py>) -> PyResult<Predictions<'py>> {
        predictions(py, &self.shared)
    }

    /// Forgets the episode: back to the prior.
    fn reset(&self) -> PyResult<()> {
        self.shared.reset()
    }

    /// Interactions learned since the last reset.
    #[getter]
    fn observations(&self) -> PyResult<usize> {
        self.shared.observations()
    }

    fn __repr__(&self) -> PyResult<String> {
        Ok(format!(
            "Rte({} gaits, {} observations)",
            self.shared.gaits,
            self.observations()?
        ))
    }
}

/// The infinite mixture of GPs (Sec. IV-E) over an adaptation system's
/// clusters and a new situation: `dpmm-xy` for a displacement system,
/// `dpmm-arc` for an arc one (which must be given every interaction's arc).
#[pyclass(module = "colearn", frozen)]
#[derive(Debug)]
pub struct MixtureLearner {
    shared: Shared,
    representation: dynamics::Representation,
}

#[pymethods]
impl MixtureLearner {
    /// The mixture over `system`'s clusters, with the offline directory
    /// `offline` it was clustered over, for episodes of at most `capacity`
    /// interactions. Raises ColearnError for a system of other priors or
    /// another kept repertoire.
    #[new]
    #[pyo3(signature = (offline, system, capacity = DEFAULT_CAPACITY))]
    fn new(offline: &Offline, system: &AdaptationSystem, capacity: usize) -> PyResult<Self> {
        let representation = system.inner.representation;
        let model = Model::mixture_of(representation);
        let inputs = learner_proc::MixtureInputs {
            system: system.inner.clone(),
            context: offline.context.clone(),
        };
        let learner = model
            .learner_with(&offline.kept, capacity, Some(&inputs))
            .map_err(errors::colearn)?;
        Ok(Self {
            shared: Shared::new(learner),
            representation,
        })
    }

    /// "xy" or "arc": what the clusters model.
    #[getter]
    fn representation(&self) -> &'static str {
        representation_name(self.representation)
    }

    /// Learns that gait `gait` moved the robot by (`dx`, `dy`) metres,
    /// along the arc `arc` = (v, omega, phi) (needed by an arc system).
    /// Raises ValueError for an unknown gait, a non-finite value, a missing
    /// arc or a full episode.
    #[pyo3(signature = (gait, dx, dy, arc = None))]
    fn observe(&self, gait: i64, dx: f64, dy: f64, arc: Option<(f64, f64, f64)>) -> PyResult<()> {
        self.shared.observe(gait, dx, dy, arc)
    }

    /// The predictions for every gait: (mean, variance), each of shape
    /// (gaits, 2), of (dx, dy); the variance is the mixture's total
    /// variance, without the execution noise.
    fn predict<'py>(&self, py: Python<'py>) -> PyResult<Predictions<'py>> {
        predictions(py, &self.shared)
    }

    /// The mixture weights behind the predictions (Eq. 53): one per
    /// cluster, then the new situation's; they sum to 1.
    fn weights<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let w = self.shared.table(|t| t.weights.clone())?;
        Ok(PyArray1::from_vec(py, w))
    }

    /// Forgets the episode: back to the prior.
    fn reset(&self) -> PyResult<()> {
        self.shared.reset()
    }

    /// Interactions learned since the last reset.
    #[getter]
    fn observations(&self) -> PyResult<usize> {
        self.shared.observations()
    }

    fn __repr__(&self) -> PyResult<String> {
        Ok(format!(
            "MixtureLearner({}, {} gaits, {} observations)",
            representation_name(self.representation),
            self.shared.gaits,
            self.observations()?
        ))
    }
}
