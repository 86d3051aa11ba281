"""Shared fixtures: the Rust binaries the Python results are compared with,
and the tiny artifacts they run on (made by the `python-fixtures` binary of
the workspace's `tests` crate, in seconds)."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _binaries_dir():
    """COLEARN_BIN_DIR, else the workspace's debug build (built if needed)."""
    if "COLEARN_BIN_DIR" in os.environ:
        return pathlib.Path(os.environ["COLEARN_BIN_DIR"])
    subprocess.run(
        ["cargo", "build", "--quiet", "-p", "colearn", "-p", "archive-proc",
         "-p", "tests", "--bins"],
        cwd=ROOT, check=True)
    return ROOT / "target" / "debug"


@pytest.fixture(scope="session")
def binary():
    directory = _binaries_dir()

    def path(name):
        p = directory / name
        if not p.exists():
            pytest.fail(f"{p} not found: build the workspace (cargo build) or set COLEARN_BIN_DIR")
        return p

    return path


@pytest.fixture(scope="session")
def artifacts(tmp_path_factory, binary):
    """A tiny offline directory, a labelled archive over it, its export, and
    its xy and arc adaptation systems clustered by `archive-proc cluster`."""
    d = tmp_path_factory.mktemp("colearn")
    subprocess.run([binary("python-fixtures"), d], check=True, capture_output=True)
    offline, db = d / "offline", d / "table.db"
    systems = {}
    for representation in ("xy", "arc"):
        out = d / f"cli-{representation}.sys"
        subprocess.run(
            [binary("archive-proc"), "cluster", "--db", db, "--offline", offline,
             "--representation", representation, "--seed", "3", "--out", out],
            check=True, capture_output=True)
        systems[representation] = out
    export = d / "export.csv"
    subprocess.run([binary("archive-proc"), "export", "--db", db, "--out", export],
                   check=True, capture_output=True)
    return {"dir": d, "offline": offline, "db": db, "systems": systems, "export": export}


def read_export(path):
    """The export's episodes: {episode id: [(gait, dx, dy, (v, omega, phi)), ...]}."""
    episodes = {}
    with open(path) as f:
        header = f.readline().strip().split(",")
        for line in f:
            row = dict(zip(header, line.strip().split(",")))
            episodes.setdefault(row["episode"], []).append((
                int(row["index"]), int(row["gait"]), float(row["dx"]), float(row["dy"]),
                (float(row["v"]), float(row["omega"]), float(row["phi"]))))
    return {e: [r[1:] for r in sorted(rows)] for e, rows in episodes.items()}
