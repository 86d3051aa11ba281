#!/usr/bin/env python3
"""The Python binding's overhead: one learner step (observe, then the
predictions read: in Python the tables come back as numpy arrays) from
Python against the same step in Rust (`colearn adapt --time-repeats`), on
the same episode, in the same run. Medians, and their ratio.

    python python/benchmarks/step_time.py [--demo out/demo] [--repeats 200]
"""

import argparse
import pathlib
import re
import statistics
import subprocess
import tempfile
import time

import colearn

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--demo", type=pathlib.Path, default=ROOT / "out" / "demo")
    parser.add_argument("--bin", type=pathlib.Path, default=ROOT / "target" / "release")
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    tmp = pathlib.Path(tempfile.mkdtemp())
    offline_dir = args.demo / "offline"
    subprocess.run([args.bin / "archive-proc", "export", "--db", args.demo / "table1.db",
                    "--out", tmp / "table1.csv"], check=True)
    system_path = tmp / "system.sys"
    colearn.cluster_archive(args.demo / "table1.db", offline_dir, system_path, seed=1)
    rows = []
    with open(tmp / "table1.csv") as f:
        header = f.readline().strip().split(",")
        for line in f:
            r = dict(zip(header, line.strip().split(",")))
            rows.append(r)
    episode = rows[0]["episode"]
    steps = [(int(r["gait"]), float(r["dx"]), float(r["dy"]),
              (float(r["v"]), float(r["omega"]), float(r["phi"])))
             for r in sorted((r for r in rows if r["episode"] == episode), key=lambda r: int(r["index"]))]

    offline = colearn.Offline(offline_dir)
    system = colearn.AdaptationSystem.load(system_path)
    for model, make in [("rte", lambda: colearn.Rte(offline.kept)),
                        ("dpmm-xy", lambda: colearn.MixtureLearner(offline, system))]:
        learner = make()
        times = []
        for _ in range(args.repeats):
            learner.reset()
            for gait, dx, dy, arc in steps:
                t = time.perf_counter()
                learner.observe(gait, dx, dy, arc=arc)
                learner.predict()
                times.append(time.perf_counter() - t)
        python_us = statistics.median(times) * 1e6
        command = [args.bin / "colearn", "adapt", "--offline", offline_dir, "--model", model,
                   "--interactions", tmp / "table1.csv", "--episode", episode,
                   "--out", tmp / "p.csv", "--time-repeats", str(args.repeats)]
        if model != "rte":
            command += ["--system", system_path]
        out = subprocess.run(command, check=True, capture_output=True, text=True).stdout
        rust_us = float(re.search(r"median ([0-9.]+) us", out).group(1))
        print(f"{model}: {len(offline.kept)} gaits, {len(steps)} steps x {args.repeats}: "
              f"Python {python_us:.1f} us, Rust {rust_us:.1f} us per step (median), "
              f"ratio {python_us / rust_us:.2f}")


if __name__ == "__main__":
    main()
