//! The GP library's regression on its own: a kernel, a constant prior mean,
//! a noise variance; maximum likelihood by the library's bounded L-BFGS-B
//! with seeded restarts (Eq. 41), and prediction (Eq. 3).

use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use crate::errors;

/// The kernel family named `name`.
fn kernel_kind(name: &str) -> PyResult<gp::KernelKind> {
    match name {
        "rbf" => Ok(gp::KernelKind::Rbf),
        "matern12" => Ok(gp::KernelKind::Matern12),
        "matern32" => Ok(gp::KernelKind::Matern32),
        "matern52" => Ok(gp::KernelKind::Matern52),
        other => Err(errors::value(format!(
            "kernel {other:?}: \"rbf\", \"matern12\", \"matern32\" or \"matern52\""
        ))),
    }
}

/// `x` as the library's points, checked: 2-D, finite, `expected_dim`
/// columns if given.
fn points(x: &PyReadonlyArray2<'_, f64>, expected_dim: Option<usize>) -> PyResult<gp::Points> {
    let view = x.as_array();
    let (rows, dim) = view.dim();
    if rows == 0 || dim == 0 {
        return Err(errors::value(format!(
            "x has shape ({rows}, {dim}): at least one row and one column"
        )));
    }
    if let Some(d) = expected_dim.filter(|&d| d != dim) {
        return Err(errors::value(format!(
            "x has {dim} columns; the model has {d} inputs"
        )));
    }
    let flat: Vec<f64> = view.iter().copied().collect();
    if !flat.iter().all(|v| v.is_finite()) {
        return Err(errors::value("x holds a NaN or an infinity"));
    }
    gp::Points::new(dim, flat).map_err(|e| errors::value(e.to_string()))
}

/// A posterior's mean and variance at some points.
type MeanAndVariance<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// A GP regression model: kernel, constant prior mean, noise variance,
/// and the data it was fitted to (if any).
#[pyclass(module = "colearn", frozen)]
#[derive(Debug, Clone)]
pub struct GpRegression {
    model: gp::GpModel,
    data: Option<gp::Dataset>,
    log_marginal_likelihood: Option<f64>,
}

#[pymethods]
impl GpRegression {
    /// A model over `dim` inputs: `kernel` one of "rbf", "matern12",
    /// "matern32", "matern52" (Eq. 4-5), one `length_scale` per input to
    /// start from, `signal_variance`, `noise_variance` and a constant
    /// prior `mean`.
    #[new]
    #[pyo3(signature = (dim, kernel = "matern52", length_scale = 1.0, signal_variance = 1.0, noise_variance = 0.01, mean = 0.0))]
    fn new(
        dim: usize,
        kernel: &str,
        length_scale: f64,
        signal_variance: f64,
        noise_variance: f64,
        mean: f64,
    ) -> PyResult<Self> {
        if dim == 0 {
            return Err(errors::value("dim: at least 1"));
        }
        let kernel =
            gp::Kernel::isotropic(kernel_kind(kernel)?, dim, length_scale, signal_variance)
                .map_err(|e| errors::value(e.to_string()))?;
        let noise =
            gp::NoiseModel::new(noise_variance).map_err(|e| errors::value(e.to_string()))?;
        if !mean.is_finite() {
            return Err(errors::value("mean must be finite"));
        }
        let model = gp::GpModel::new(kernel, gp::MeanFunction::constant(mean), noise)
            .map_err(|e| errors::value(e.to_string()))?;
        Ok(Self {
            model,
            data: None,
            log_marginal_likelihood: None,
        })
    }

    /// Fits the kernel's length scales, its signal variance and the noise
    /// variance to (`x`, `y`) by maximum likelihood (Eq. 41; `restarts`
    /// random restarts seeded by `seed`, besides the start from this
    /// model). Returns the fitted model, conditioned on the data. The GIL
    /// is released while it runs.
    #[pyo3(signature = (x, y, restarts = 3, seed = 1))]
    fn fit(
        &self,
        py: Python<'_>,
        x: PyReadonlyArray2<'_, f64>,
        y: PyReadonlyArray1<'_, f64>,
        restarts: usize,
        seed: u64,
    ) -> PyResult<Self> {
        let data = self.dataset(&x, &y)?;
        let config = gp::MleConfig {
            restarts,
            seed,
            ..gp::MleConfig::default()
        };
        let initial = self.model.clone();
        let fit = py
            .detach(|| gp::fit_mle(&initial, std::slice::from_ref(&data), &config))
            .map_err(errors::colearn)?;
        Ok(Self {
            model: fit.model,
            log_marginal_likelihood: Some(fit.log_marginal_likelihood),
            data: Some(data),
        })
    }

    /// This model (its parameters unchanged) conditioned on (`x`, `y`).
    fn condition(
        &self,
        x: PyReadonlyArray2<'_, f64>,
        y: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Self> {
        let data = self.dataset(&x, &y)?;
        let lml = self
            .model
            .log_marginal_likelihood(&data)
            .map_err(errors::colearn)?;
        Ok(Self {
            model: self.model.clone(),
            data: Some(data),
            log_marginal_likelihood: Some(lml),
        })
    }

    /// The posterior at the rows of `x`: (mean, variance of the latent
    /// function), each of shape (rows,). Without data, the prior.
    fn predict<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'_, f64>,
    ) -> PyResult<MeanAndVariance<'py>> {
        let at = points(&x, Some(self.model.dim()))?;
        let prediction = match &self.data {
            Some(data) => {
                let posterior = self.model.condition(data).map_err(errors::colearn)?;
                posterior.predict(&at, None).map_err(errors::colearn)?
            }
            None => prior(&self.model, &at)?,
        };
        Ok((
            PyArray1::from_vec(py, prediction.mean),
            PyArray1::from_vec(py, prediction.variance),
        ))
    }

    /// Per input, the kernel's length scale.
    #[getter]
    fn length_scales<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.model.kernel.length_scales)
    }

    /// The kernel's signal variance.
    #[getter]
    fn signal_variance(&self) -> f64 {
        self.model.kernel.signal_variance
    }

    /// The noise variance.
    #[getter]
    fn noise_variance(&self) -> f64 {
        self.model.noise.variance
    }

    /// The log marginal likelihood (Eq. 42) of the data it was fitted to or
    /// conditioned on; None without data.
    #[getter]
    fn log_marginal_likelihood(&self) -> Option<f64> {
        self.log_marginal_likelihood
    }

    fn __repr__(&self) -> String {
        format!(
            "GpRegression({:?}, length scales {:?}, signal variance {}, noise variance {}, {} points)",
            self.model.kernel.kind,
            self.model.kernel.length_scales,
            self.model.kernel.signal_variance,
            self.model.noise.variance,
            self.data.as_ref().map_or(0, gp::Dataset::len)
        )
    }
}

impl GpRegression {
    fn dataset(
        &self,
        x: &PyReadonlyArray2<'_, f64>,
        y: &PyReadonlyArray1<'_, f64>,
    ) -> PyResult<gp::Dataset> {
        let inputs = points(x, Some(self.model.dim()))?;
        let targets: Vec<f64> = y.as_array().iter().copied().collect();
        if targets.len() != inputs.len() {
            return Err(errors::value(format!(
                "x has {} rows and y {} values",
                inputs.len(),
                targets.len()
            )));
        }
        if !targets.iter().all(|v| v.is_finite()) {
            return Err(errors::value("y holds a NaN or an infinity"));
        }
        gp::Dataset::new(inputs, targets).map_err(|e| errors::value(e.to_string()))
    }
}

/// The prior at `at`: the mean function and the signal variance.
fn prior(model: &gp::GpModel, at: &gp::Points) -> PyResult<gp::Prediction> {
    let mean = (0..at.len())
        .map(|i| model.mean.value(at.row(i), None))
        .collect::<Result<Vec<f64>, _>>()
        .map_err(errors::colearn)?;
    Ok(gp::Prediction {
        variance: vec![model.kernel.signal_variance; at.len()],
        mean,
    })
}
