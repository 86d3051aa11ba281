"""Bad input is a Python exception with the Rust error's message, never a
crash: wrong shapes, NaN, an unknown gait, a truncated file, a missing arc."""

import numpy as np
import pytest

import colearn


def test_an_unknown_gait_or_a_nan_is_a_value_error(artifacts):
    kept = colearn.Offline(artifacts["offline"]).kept
    rte = colearn.Rte(kept)
    with pytest.raises(ValueError, match="unknown gait"):
        rte.observe(len(kept), 0.1, 0.0)
    with pytest.raises(ValueError, match="unknown gait"):
        rte.observe(-1, 0.1, 0.0)
    with pytest.raises(ValueError, match="not finite"):
        rte.observe(0, float("nan"), 0.0)
    assert rte.observations == 0
    rte.observe(0, 0.1, 0.0)
    assert rte.observations == 1


def test_a_full_episode_is_a_value_error(artifacts):
    rte = colearn.Rte(colearn.Offline(artifacts["offline"]).kept, capacity=2)
    rte.observe(0, 0.1, 0.0)
    rte.observe(1, 0.1, 0.0)
    with pytest.raises(ValueError, match="capacity"):
        rte.observe(2, 0.1, 0.0)


def test_an_arc_system_needs_arcs(artifacts):
    offline = colearn.Offline(artifacts["offline"])
    learner = colearn.MixtureLearner(offline, colearn.AdaptationSystem.load(artifacts["systems"]["arc"]))
    with pytest.raises(ValueError, match="arc"):
        learner.observe(0, 0.1, 0.0)
    with pytest.raises(ValueError, match="not finite"):
        learner.observe(0, 0.1, 0.0, arc=(0.1, float("inf"), 0.0))


def test_a_truncated_or_missing_file_is_a_colearn_error(artifacts, tmp_path):
    system = artifacts["systems"]["xy"].read_bytes()
    truncated = tmp_path / "truncated.sys"
    truncated.write_bytes(system[: len(system) // 2])
    with pytest.raises(colearn.ColearnError) as e:
        colearn.AdaptationSystem.load(truncated)
    assert "truncated.sys" in str(e.value)
    with pytest.raises(colearn.ColearnError):
        colearn.Repertoire.load(tmp_path / "missing.rep")
    with pytest.raises(colearn.ColearnError):
        colearn.Offline(tmp_path)
    with pytest.raises(colearn.ColearnError):
        colearn.cluster_archive(tmp_path / "missing.db", artifacts["offline"], tmp_path / "x.sys")
    with pytest.raises(ValueError, match="representation"):
        colearn.cluster_archive(artifacts["db"], artifacts["offline"], tmp_path / "x.sys",
                                representation="polar")


def test_regression_refuses_bad_shapes_and_nan():
    gp = colearn.GpRegression(2)
    x = np.zeros((3, 2))
    with pytest.raises(ValueError, match="rows"):
        gp.fit(x, np.zeros(4))
    with pytest.raises(ValueError, match="columns"):
        gp.fit(np.zeros((3, 3)), np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        gp.fit(x, np.array([0.0, np.nan, 1.0]))
    with pytest.raises(TypeError):
        gp.fit(np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="kernel"):
        colearn.GpRegression(2, kernel="cosine")
