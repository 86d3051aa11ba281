"""A Rerun viewer layout (a blueprint, `.rbl`) for a colearn recording.

    colearn maze ... --record maze.rrd          # a colearn built with --features record
    python python/examples/recording_layout.py maze.rrd maze.rbl
    rerun maze.rrd maze.rbl
    python python/examples/recording_layout.py maze.rrd maze.rbl --screenshot maze.png

Reads the recording's entities with Rerun's own reader and lays them out:
the maze with every robot's pose, path, executed and predicted motion and
collisions (large, left); each robot's mixture weights over the steps; the
system versions behind the robots' tables and the archive's; the events
(episode starts, collisions, systems published). The time cursor follows the
last step, so the viewer opens on the whole run. With --screenshot, the
viewer is run headless (no window, no display: a software Vulkan driver such
as mesa's lavapipe serves) and saves what it shows. Needs rerun-sdk (`pip
install './python[record]'`).
"""

import argparse
import os
import pathlib
import re
import shutil
import signal
import subprocess
import tempfile
import time

import rerun as rr
import rerun.blueprint as rrb

# A recording's application id (colearn's `record` module).
APPLICATION = "colearn"
# Robots with a weights view of their own; the others share one.
OWN_WEIGHT_VIEWS = 3


# Metres of floor shown around the walls.
MARGIN = 1.0


def read(path):
    """The recording's entity paths, and the walls' extent ((x0, x1), (y0, y1))."""
    paths, points = set(), []
    for chunk in rr.experimental.RrdReader(path).stream():
        paths.add(chunk.entity_path)
        if chunk.entity_path == "/maze/walls":
            batch = chunk.to_record_batch()
            for row in batch.column("LineStrips2D:strips").to_pylist():
                points += [p for strip in row for p in strip]
    extent = None
    if points:
        xs, ys = [p[0] for p in points], [p[1] for p in points]
        extent = ((min(xs), max(xs)), (min(ys), max(ys)))
    return sorted(paths), extent


def layout(paths, extent):
    # A robot's entities sit under `[ROOT/]robots/ID/` (a fleet run both
    # ways has a root per way: /sharing_on, /sharing_off).
    robots = sorted({m.group(0) for p in paths if (m := re.match(r"^(/[^/]+)*?/robots/\d+", p))})
    weighted = [r for r in robots if any(p.startswith(f"{r}/weights/") for p in paths)]

    def name(robot):
        root, _, number = robot.rpartition("/robots/")
        return f"{root.strip('/').replace('_', ' ')} robot {number}".strip()

    weight_views = [
        rrb.TimeSeriesView(name=f"{name(r)}: mixture weights (Eq. 53)", contents=f"{r}/weights/**")
        for r in weighted[:OWN_WEIGHT_VIEWS]
    ]
    if len(weighted) > OWN_WEIGHT_VIEWS:
        weight_views.append(rrb.TimeSeriesView(
            name=f"{len(weighted) - OWN_WEIGHT_VIEWS} more robots: mixture weights",
            contents=[f"{r}/weights/**" for r in weighted[OWN_WEIGHT_VIEWS:]]))
    versions = [p for p in paths if p.endswith("/system_version")]
    events = [p for p in paths if p.endswith("/events")]
    side = weight_views + [
        rrb.TimeSeriesView(name="system versions", contents=versions or ["/archive/**"]),
        rrb.TextLogView(name="events", contents=events or ["/**"]),
    ]
    bounds = None
    if extent is not None:
        (x0, x1), (y0, y1) = extent
        bounds = rrb.VisualBounds2D(x_range=[x0 - MARGIN, x1 + MARGIN],
                                    y_range=[y0 - MARGIN, y1 + MARGIN])
    maze = rrb.Spatial2DView(name="maze", origin="/", visual_bounds=bounds,
                             contents=["/maze/**"] + [f"{r}/**" for r in robots])
    return rrb.Blueprint(
        rrb.Horizontal(maze, rrb.Vertical(*side), column_shares=[3, 2]),
        # The robots' timeline (the archive's systems are also on
        # `fleet_time`, seconds since the fleet started).
        rrb.TimePanel(timeline="step", play_state="following"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def screenshot(recording, blueprint, out, size, settle, port):
    """Opens `recording` with `blueprint` in a headless viewer, waits
    `settle` seconds for it to load, and has it save what it shows to `out`."""
    viewer = shutil.which("rerun")
    if viewer is None:
        raise SystemExit("no `rerun` on PATH: pip install './python[record]'")
    out = pathlib.Path(out).resolve()
    with tempfile.TemporaryFile(mode="w+") as log:
        process = subprocess.Popen(
            [viewer, "--headless", "--window-size", size, "--port", str(port), recording,
             blueprint],
            stdout=subprocess.DEVNULL, stderr=log, text=True,
            # `rerun` may be a launcher of the viewer's binary: end both.
            start_new_session=True)
        try:
            time.sleep(settle)
            if process.poll() is not None:
                log.seek(0)
                raise SystemExit(f"the viewer stopped ({process.returncode}): {log.read()}")
            client = rr.experimental.ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
            client.save_screenshot(str(out))
            wait_for_file(out)
        finally:
            stop(process)


def wait_for_file(path, timeout=10.0, step=0.2):
    """Waits until `path` exists and its size has stopped changing (the
    viewer writes it on one of its next frames)."""
    size, deadline = -1, time.monotonic() + timeout
    while time.monotonic() < deadline:
        now = path.stat().st_size if path.exists() else -1
        if now > 0 and now == size:
            return
        size = now
        time.sleep(step)
    raise SystemExit(f"the viewer wrote no complete {path} in {timeout:.0f} s")


def stop(process):
    """Ends the viewer's process group: SIGTERM, then SIGKILL."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            break
        try:
            process.wait(timeout=10)
            break
        except subprocess.TimeoutExpired:
            continue


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", help="a .rrd written by colearn ... --record")
    parser.add_argument("out", help="the blueprint to write (.rbl)")
    parser.add_argument("--screenshot", metavar="PNG", help="also save the viewer's picture here")
    parser.add_argument("--size", default="1600x1000", help="the viewer's size, points")
    parser.add_argument("--settle", type=float, default=8.0,
                        help="seconds to let the viewer load before the screenshot")
    parser.add_argument("--port", type=int, default=9877, help="the headless viewer's gRPC port")
    args = parser.parse_args()
    paths, extent = read(args.recording)
    if not any("/robots/" in p for p in paths):
        parser.error(f"{args.recording}: no robot's entities; is it a colearn recording?")
    layout(paths, extent).save(APPLICATION, args.out)
    print(f"wrote {args.out}: open with `rerun {args.recording} {args.out}`")
    if args.screenshot:
        pathlib.Path(args.screenshot).unlink(missing_ok=True)
        screenshot(args.recording, args.out, args.screenshot, args.size, args.settle, args.port)
        print(f"wrote {args.screenshot}")


if __name__ == "__main__":
    main()
