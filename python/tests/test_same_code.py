"""The Python package runs the same code as the processes: its learners'
predictions equal `colearn adapt`'s (the learner process's construction and
input) to 1e-12, and its clustering gives the same system as `archive-proc
cluster`."""

import csv
import subprocess

import numpy as np
import pytest

import colearn
from conftest import read_export

TOLERANCE = 1e-12


def rust_predictions(binary, artifacts, model, episode, tmp_path, system=None):
    """`colearn adapt`'s predictions after each interaction: {step: (mean, var)}."""
    out, weights = tmp_path / f"{model}.csv", tmp_path / f"{model}-weights.csv"
    command = [binary("colearn"), "adapt", "--offline", artifacts["offline"], "--model", model,
               "--interactions", artifacts["export"], "--episode", episode,
               "--out", out, "--weights", weights]
    if system is not None:
        command += ["--system", system]
    subprocess.run(command, check=True, capture_output=True)
    steps = {}
    with open(out) as f:
        for row in csv.DictReader(f):
            mean, var = steps.setdefault(int(row["step"]), ([], []))
            mean.append((float(row["mean_dx"]), float(row["mean_dy"])))
            var.append((float(row["var_dx"]), float(row["var_dy"])))
    table = {s: (np.array(m), np.array(v)) for s, (m, v) in steps.items()}
    with open(weights) as f:
        w = {int(r[0]): np.array([float(x) for x in r[1:] if x]) for r in csv.reader(f)}
    return table, w


def compare(learner, interactions, rust, rust_weights=None):
    for step in range(len(interactions) + 1):
        if step > 0:
            gait, dx, dy, arc = interactions[step - 1]
            learner.observe(gait, dx, dy, arc=arc)
        mean, var = learner.predict()
        np.testing.assert_allclose(mean, rust[step][0], rtol=0, atol=TOLERANCE)
        np.testing.assert_allclose(var, rust[step][1], rtol=0, atol=TOLERANCE)
        if rust_weights is not None:
            np.testing.assert_allclose(learner.weights(), rust_weights[step], rtol=0, atol=TOLERANCE)
            assert abs(learner.weights().sum() - 1.0) < 1e-9
    assert learner.observations == len(interactions)


def an_episode(artifacts):
    episodes = read_export(artifacts["export"])
    episode = sorted(episodes)[0]
    return episode, episodes[episode]


def test_rte_predicts_as_the_learner_process(binary, artifacts, tmp_path):
    episode, interactions = an_episode(artifacts)
    rust, _ = rust_predictions(binary, artifacts, "rte", episode, tmp_path)
    kept = colearn.Offline(artifacts["offline"]).kept
    compare(colearn.Rte(kept), interactions, rust)


@pytest.mark.parametrize("representation,model", [("xy", "dpmm-xy"), ("arc", "dpmm-arc")])
def test_the_mixtures_predict_as_the_learner_process(binary, artifacts, tmp_path, representation, model):
    episode, interactions = an_episode(artifacts)
    system_path = artifacts["systems"][representation]
    rust, weights = rust_predictions(binary, artifacts, model, episode, tmp_path, system_path)
    offline = colearn.Offline(artifacts["offline"])
    system = colearn.AdaptationSystem.load(system_path)
    assert system.representation == representation
    learner = colearn.MixtureLearner(offline, system)
    assert learner.weights().shape == (system.clusters + 1,)
    compare(learner, interactions, rust, weights)
    # reset: back to the prior, as the process does at an episode's start.
    learner.reset()
    np.testing.assert_allclose(learner.predict()[0], rust[0][0], rtol=0, atol=TOLERANCE)


@pytest.mark.parametrize("representation", ["xy", "arc"])
def test_clustering_from_python_gives_archive_procs_system(artifacts, tmp_path, representation):
    out = tmp_path / f"py-{representation}.sys"
    report = colearn.cluster_archive(artifacts["db"], artifacts["offline"], out,
                                     representation=representation, seed=3)
    ours = colearn.AdaptationSystem.load(out)
    theirs = colearn.AdaptationSystem.load(artifacts["systems"][representation])
    assert ours.assignment() == theirs.assignment()
    assert ours.clusters == theirs.clusters == report["clusters"]
    assert abs(ours.log_posterior - theirs.log_posterior) <= TOLERANCE * max(1.0, abs(theirs.log_posterior))
    assert report["episodes"] == theirs.episodes
    assert report["last_line"].startswith("cluster:")
    # The saved files are the same bytes but for nothing: same system.
    assert out.read_bytes() == artifacts["systems"][representation].read_bytes()


def export_episodes(path):
    """The export's episodes as `cluster_episodes` takes them, in upload order."""
    episodes = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            e = episodes.setdefault(row["episode"], {"id": row["episode"], "robot": int(row["robot"]),
                                                     "rows": []})
            e["rows"].append(row)
    out = []
    for e in episodes.values():
        rows = sorted(e.pop("rows"), key=lambda r: int(r["index"]))
        e["gaits"] = [int(r["gait"]) for r in rows]
        e["displacements"] = [(float(r["dx"]), float(r["dy"])) for r in rows]
        e["yaw_changes"] = [float(r["yaw"]) for r in rows]
        e["arcs"] = [(float(r["v"]), float(r["omega"]), float(r["phi"])) for r in rows]
        e["collided"] = [r["collided"] == "1" for r in rows]
        out.append(e)
    return out


def archive_labels(db):
    """The archive's labels: {episode id (32 hex digits): environment name}."""
    import sqlite3
    with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as c:
        return {bytes(k).hex(): name for k, name in c.execute("SELECT episode, label FROM episode_labels")}


@pytest.mark.parametrize("representation", ["xy", "arc"])
def test_clustering_episodes_given_as_arrays_gives_archive_procs_system(artifacts, tmp_path, representation):
    episodes = export_episodes(artifacts["export"])
    labels = archive_labels(artifacts["db"])
    assert labels, "the fixture's archive is labelled"
    for e in episodes:
        e["label"] = labels[e["id"]]
    out = tmp_path / f"arrays-{representation}.sys"
    report = colearn.cluster_episodes(episodes, artifacts["offline"], out,
                                      representation=representation, seed=3)
    assert out.read_bytes() == artifacts["systems"][representation].read_bytes()
    assert report["episodes"] == len(episodes)
    # The agreement with the labels is the archive's own report's.
    theirs = colearn.cluster_archive(artifacts["db"], artifacts["offline"], tmp_path / "db.sys",
                                     representation=representation, seed=3)
    for key in ("labelled", "misclassified", "ari", "unmatched", "last_line"):
        assert report[key] == theirs[key], key
    # The episodes were stored where the report says, and read back the same.
    assert report["db"].exists()
    again = colearn.cluster_archive(report["db"], artifacts["offline"], tmp_path / "again.sys",
                                    representation=representation, seed=3)
    assert (tmp_path / "again.sys").read_bytes() == out.read_bytes()
    assert "labelled" not in again, "labels are the report's, not stored"
