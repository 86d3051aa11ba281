#!/usr/bin/env python3
"""Adapt to a damaged robot's interactions with colearn's mixture learner,
and plot how the mixture's weights move from the archive's clusters as it
learns.

    cargo build --release && ./target/release/colearn demo   # the artifacts
    pip install ./python[examples]
    python python/examples/adapt.py                          # out/adapt-example/

It loads the demo's offline directory, clusters its archive of other robots'
episodes (Table I's, out/demo/table1.db) into an adaptation system, reads a
damaged robot's interactions from an episodes CSV (`archive-proc export`;
by default the demo's robot 201, env 2, when it ran alone), and feeds them
to the learner one at a time, as the learner process does.
"""

import argparse
import csv
import pathlib
import subprocess
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import colearn  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]


def read_episode(path, episode=None):
    """One episode's interactions from an `archive-proc export` CSV, in order."""
    rows = []
    with open(path) as f:
        for row in csv.DictReader(f):
            if episode is None:
                episode = row["episode"]
            if row["episode"] == episode:
                arc = (float(row["v"]), float(row["omega"]), float(row["phi"]))
                rows.append((int(row["index"]), int(row["gait"]), float(row["dx"]), float(row["dy"]), arc))
    if not rows:
        raise SystemExit(f"{path}: no interactions of episode {episode}")
    return episode, [r[1:] for r in sorted(rows)]


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--demo", type=pathlib.Path, default=ROOT / "out" / "demo",
                        help="the demo's folder (colearn demo)")
    parser.add_argument("--interactions", type=pathlib.Path,
                        help="an episodes CSV (archive-proc export); default: the demo's robot 201 alone")
    parser.add_argument("--episode", help="its episode to adapt to (default: the first)")
    parser.add_argument("--out", type=pathlib.Path, default=ROOT / "out" / "adapt-example")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    offline = colearn.Offline(args.demo / "offline")
    print(offline)
    started = time.perf_counter()
    report = colearn.cluster_archive(args.demo / "table1.db", args.demo / "offline",
                                     args.out / "system.sys", representation="xy", seed=1)
    print(f"{report['last_line']} ({time.perf_counter() - started:.1f} s)")
    system = colearn.AdaptationSystem.load(args.out / "system.sys")

    interactions = args.interactions
    if interactions is None:
        interactions = args.out / "robot-201.csv"
        subprocess.run([ROOT / "target" / "release" / "archive-proc", "export",
                        "--db", args.demo / "fleet" / "share-off" / "archive-201.db",
                        "--out", interactions], check=True)
    episode, steps = read_episode(interactions, args.episode)

    learner = colearn.MixtureLearner(offline, system)
    weights = [learner.weights()]
    errors = []
    for gait, dx, dy, arc in steps:
        mean, _ = learner.predict()
        errors.append(float(np.hypot(*(mean[gait] - (dx, dy)))))
        learner.observe(gait, dx, dy, arc=arc)
        weights.append(learner.weights())
    weights = np.array(weights)
    print(f"episode {episode}: {len(steps)} interactions")
    print(f"prediction error of the executed gait, first 5 steps: {np.round(errors[:5], 3)} m")
    print(f"                                        last 5 steps: {np.round(errors[-5:], 3)} m")
    final = ", ".join(f"{w:.2f}" for w in weights[-1])
    print(f"final weights (clusters 1..{system.clusters}, then a new situation): {final}")

    figure, axis = plt.subplots(figsize=(7, 4))
    for k in range(weights.shape[1]):
        label = f"cluster {k + 1}" if k < system.clusters else "new situation"
        axis.plot(weights[:, k], label=label)
    axis.set_xlabel("interactions learned")
    axis.set_ylabel("mixture weight (Eq. 53)")
    axis.set_title(f"adapting to episode {episode[:8]}... with {system.clusters} clusters")
    axis.legend()
    figure.tight_layout()
    figure.savefig(args.out / "weights.png", dpi=120)
    print(f"wrote {args.out / 'weights.png'}")


if __name__ == "__main__":
    main()
