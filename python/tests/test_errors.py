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


def an_episode(n=3):
    return {"gaits": list(range(n)), "displacements": np.full((n, 2), 0.1),
            "yaw_changes": np.zeros(n), "arcs": np.tile([0.1, 0.01, 0.0], (n, 1))}


@pytest.mark.parametrize("change,message", [
    (lambda e: e.pop("arcs"), "episode 1: no \"arcs\""),
    (lambda e: e.update(displacements=np.zeros((3, 3))), "episode 1: displacements has shape"),
    (lambda e: e.update(yaw_changes=np.zeros(2)), "episode 1: yaw_changes has shape"),
    (lambda e: e["displacements"].__setitem__((1, 0), np.nan), "episode 1"),
    (lambda e: e.update(gaits=[0, 1, 10**6]), "episode 1: interaction 2: gait 1000000 is not in"),
    (lambda e: e.update(gaits=[0, -1, 2]), "episode 1: interaction 1: gait -1 is not a gait index"),
    (lambda e: e.update(gaits=[0, 1.7, 2]), "episode 1: gaits holds float64"),
    (lambda e: e.update(gaits=[], displacements=[], yaw_changes=[], arcs=[]),
     "episode 1: the episode has no interaction"),
    (lambda e: e.update(displacements=[0.1, 0.1, 0.1]), "episode 1: displacements has shape"),
    (lambda e: e.update(collided=["yes", "no", "no"]), "episode 1: collided holds"),
    (lambda e: e.update(robot=-3), "episode 1: robot:"),
    (lambda e: e.update(id="+1"), "episode 1: id \"\\+1\""),
    (lambda e: e.update(gait=[0]), "episode 1: unknown key \"gait\""),
    (lambda e: e.update(id="zz"), "episode 1: id \"zz\""),
    (lambda e: e.update(id="0"), "episode 1: id 0+ is another episode's too"),
])
def test_bad_episodes_are_value_errors_naming_the_episode(artifacts, tmp_path, change, message):
    first, second = an_episode(), an_episode()
    first["id"] = "0"
    change(second)
    with pytest.raises(ValueError, match=message):
        colearn.cluster_episodes([first, second], artifacts["offline"], tmp_path / "x.sys")
    assert not (tmp_path / "x.sys").exists()


def test_no_episodes_or_a_non_dict_is_refused(artifacts, tmp_path):
    with pytest.raises(ValueError, match="no episodes"):
        colearn.cluster_episodes([], artifacts["offline"], tmp_path / "x.sys")
    with pytest.raises(TypeError, match="episode 0: a dict"):
        colearn.cluster_episodes([[1, 2]], artifacts["offline"], tmp_path / "x.sys")
