"""`colearn maze --record FILE.rrd` read back with Rerun's own reader (the
Python SDK's `rerun.experimental.RrdReader`): the entities a recording must
hold, with as many rows as the run's steps.csv says.

Needs a colearn built with `--features record` (COLEARN_RECORD_BIN) and the
rerun-sdk package (the `record` extra): `scripts/test-recording` builds and
installs both and runs this file. The README's test command (CI) runs only
the refusal test: the Rerun SDK's build is 12 minutes on 2 cores
(docs/measurements.md).
"""

import csv
import os
import pathlib
import subprocess
from collections import Counter

import pytest



@pytest.fixture(scope="session")
def recording_binary():
    path = os.environ.get("COLEARN_RECORD_BIN")
    if not path:
        pytest.skip("COLEARN_RECORD_BIN is not set: scripts/test-recording builds colearn "
                    "with --features record and runs this")
    return pathlib.Path(path)


@pytest.fixture(scope="session")
def rerun():
    return pytest.importorskip(
        "rerun", reason="rerun-sdk is not installed (pip install './python[record]')")


def rows_per_entity(rerun, path):
    """{(entity path, static): rows} over the file's recording store."""
    rows = Counter()
    for chunk in rerun.experimental.RrdReader(path).stream():
        rows[(chunk.entity_path, chunk.is_static)] += chunk.num_rows
    return rows


def test_a_maze_run_records_every_step_of_every_entity(tmp_path, artifacts, recording_binary,
                                                       rerun):
    out, rrd = tmp_path / "maze", tmp_path / "maze.rrd"
    starts = 2
    subprocess.run(
        [recording_binary, "maze", "--repertoire", artifacts["offline"] / "kept.rep",
         "--model", "dpmm-xy", "--system", artifacts["systems"]["xy"],
         "--offline", artifacts["offline"], "--starts", str(starts), "--max-steps", "12",
         "--threads", "1", "--out", out, "--record", rrd],
        check=True, capture_output=True)
    with open(out / "steps.csv") as f:
        steps = list(csv.DictReader(f))
    collisions = sum(s["collided"] == "true" for s in steps)
    assert steps, "the run executed no step"

    rows = rows_per_entity(rerun, rrd)
    # The maze, once and static.
    for entity in ("/maze/walls", "/maze/exit", "/maze/suggested_path"):
        assert rows[(entity, True)] == 1, entity
    robot = "/robots/1"
    # Every step; poses also at each episode's start.
    assert rows[(f"{robot}/executed", False)] == len(steps)
    assert rows[(f"{robot}/predicted", False)] == len(steps)
    assert rows[(f"{robot}/pose", False)] == len(steps) + starts
    assert rows[(f"{robot}/heading", False)] == len(steps) + starts
    assert rows[(f"{robot}/trail", False)] == len(steps) + starts
    assert rows[(f"{robot}/collisions", False)] == collisions
    assert rows[(f"{robot}/events", False)] == starts + collisions
    # The mixture's weights behind every step: the clusters' and the new
    # situation's.
    assert rows[(f"{robot}/weights/new_situation", False)] == len(steps)
    clusters = [e for (e, _) in rows if e.startswith(f"{robot}/weights/cluster_")]
    assert clusters, "no cluster's weights"
    for entity in clusters:
        assert rows[(entity, False)] == len(steps), entity
    assert rows[(f"{robot}/system_version", False)] == len(steps)


def test_without_the_writer_record_is_refused_before_the_run(tmp_path, artifacts, binary):
    # The test build's colearn has no Rerun writer: it says so at once.
    result = subprocess.run(
        [binary("colearn"), "maze", "--repertoire", artifacts["offline"] / "kept.rep",
         "--starts", "1", "--out", tmp_path / "out", "--record", tmp_path / "x.rrd"],
        capture_output=True, text=True)
    assert result.returncode != 0
    assert "--features record" in result.stderr
    assert not (tmp_path / "out" / "steps.csv").exists()
