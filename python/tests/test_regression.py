"""The GP library's regression from Python: a maximum-likelihood fit that
recovers a smooth function, seeded and repeatable."""

import numpy as np

import colearn


def test_a_fit_recovers_a_smooth_function_and_is_repeatable():
    rng = np.random.default_rng(0)
    x = rng.uniform(-3, 3, size=(40, 1))
    y = np.sin(x[:, 0]) + rng.normal(0, 0.05, size=40)
    start = colearn.GpRegression(1, kernel="rbf")
    fit = start.fit(x, y, restarts=2, seed=7)
    assert fit.log_marginal_likelihood is not None
    assert fit.log_marginal_likelihood > start.condition(x, y).log_marginal_likelihood
    at = np.linspace(-2.5, 2.5, 11)[:, None]
    mean, var = fit.predict(at)
    assert np.max(np.abs(mean - np.sin(at[:, 0]))) < 0.15
    assert np.all(var >= 0) and np.all(var < 0.05)
    # The noise it found is near the truth (0.05^2).
    assert 1e-4 < fit.noise_variance < 1e-2
    again = start.fit(x, y, restarts=2, seed=7)
    np.testing.assert_array_equal(again.length_scales, fit.length_scales)
    # Without data: the prior.
    prior_mean, prior_var = start.predict(at)
    np.testing.assert_array_equal(prior_mean, np.zeros(11))
    np.testing.assert_array_equal(prior_var, np.ones(11))
