#!/usr/bin/env python3
"""Reads a `colearn fleet --transport zenoh --kill-archive-after ...` (or
`--hosts netns --link-faults ...`) run's logs and archive: whether every
episode is stored once, how long the uplinks took to notice each archive
kill or cut link, to see the archive again, and to drain what waited.

    scripts/fleet-faults.py OUT      # OUT as given to colearn fleet --out
"""
import datetime
import glob
import re
import sqlite3
import statistics
import sys


def stamp(line):
    return datetime.datetime.fromisoformat(line[:26]).timestamp()


def summary(values):
    if not values:
        return "none"
    return f"median {statistics.median(values) * 1e3:.0f} ms, worst {max(values) * 1e3:.0f} ms ({len(values)})"


def main(out):
    way = f"{out}/share-on/"
    db = sqlite3.connect(way + "archive.db")
    rows, distinct = db.execute("select count(*), count(distinct id) from episodes").fetchone()
    per_robot = db.execute("select robot, count(*) from episodes group by robot order by robot").fetchall()
    print(f"archive: {rows} episodes, {distinct} distinct ids; per robot {per_robot}")
    # colearn.log is appended to by every run into OUT, the uplinks' logs
    # are this run's only: its kills are those after the uplinks started.
    paths = glob.glob(way + "uplink-*.log")
    began = min(stamp(open(p).readline()) for p in paths)
    log = open(f"{out}/colearn.log").read().splitlines()
    kills = [stamp(l) for l in log if "killing the archive" in l and stamp(l) >= began]
    restarts = [stamp(l) for l in log if ("restarting the killed archive" in l or "killed (fault injection); restarting it" in l) and stamp(l) >= began]
    notice, back, drain, retried, forwarded = [], [], [], 0, 0
    for path in paths:
        lines = open(path).read().splitlines()
        downs = [stamp(l) for l in lines if "liveliness changed up=false" in l]
        ups = [stamp(l) for l in lines if "liveliness changed up=true" in l]
        for k in kills:
            after = [d - k for d in downs if d >= k]
            if after:
                notice.append(min(after))
        for r in restarts:
            after = [u - r for u in ups if u >= r]
            if after:
                back.append(min(after))
        for l in lines:
            if "episode forwarded" not in l:
                continue
            forwarded += 1
            if int(re.search(r"attempts=(\d+)", l).group(1)) > 1:
                retried += 1
                t = stamp(l)
                before = [u for u in ups if u <= t]
                if before:
                    drain.append(t - max(before))
    # Link faults: each cuts one robot's link; its uplink alone notices.
    cut_re = re.compile(r"taking robot (\d+)'s link down \(([^)]*)\)")
    up_re = re.compile(r"robot (\d+)'s link is up again")
    cuts = [(stamp(l), int(m.group(1)), m.group(2)) for l in log if (m := cut_re.search(l)) and stamp(l) >= began]
    links_up = [(stamp(l), int(m.group(1))) for l in log if (m := up_re.search(l)) and stamp(l) >= began]
    if cuts:
        cut_notice, cut_back, cut_drain = {}, [], []
        for t, robot, how in cuts:
            lines = open(f"{way}uplink-{robot}.log").read().splitlines()
            restored = [u for u, r in links_up if r == robot and u >= t]
            u = min(restored) if restored else float("inf")
            # This cut's window ends where the robot's next cut begins.
            later = [c for c, r, _ in cuts if r == robot and c > t]
            end = min(later) if later else float("inf")
            # Noticed while cut (an uplink not yet connected notices nothing).
            downs = [stamp(l) for l in lines if "liveliness changed up=false" in l and t <= stamp(l) < u]
            if downs:
                cut_notice.setdefault(how, []).append(min(downs) - t)
            if not restored:
                continue
            ups = [stamp(l) for l in lines if "liveliness changed up=true" in l and u <= stamp(l) < end]
            if ups:
                cut_back.append(min(ups) - u)
            # Retried episodes forwarded after the link came back: the drain.
            late = [stamp(l) for l in lines if "episode forwarded" in l and u <= stamp(l) < end
                    and int(re.search(r"attempts=(\d+)", l).group(1)) > 1]
            if late:
                cut_drain.append(max(late) - u)
        print(f"link faults {len(cuts)}, links restored {len(links_up)}")
        for how, values in sorted(cut_notice.items()):
            print(f"cut ({how}) -> the robot's uplink notices the token gone: {summary(values)}")
        print(f"link up -> the uplink sees the token again: {summary(cut_back)}")
        print(f"link up -> its last waiting episode stored: {summary(cut_drain)}")
    if cuts and not kills:
        return
    print(f"kills {len(kills)}, restarts {len(restarts)}")
    print(f"kill -> uplink notices the token gone: {summary(notice)}")
    print(f"restart -> uplink sees the token again: {summary(back)}")
    print(f"forwarded {forwarded}, {retried} after more than one attempt; stored after the token came back: {summary(drain)}")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
