#!/usr/bin/env python3
"""Lists the longest Rust functions of the workspace (vendored code and
tests left out): `scripts/longest-fns.py [N]`. A function's length is its
lines from `fn` to its closing brace, found by counting braces outside
strings, chars and comments: rough, but the same rule before and after."""
import pathlib
import re
import sys

FN = re.compile(r"^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?(extern\s+\"[^\"]*\"\s+)?fn\s+(\w+)")


def strip(line, state):
    """The line without strings, chars and comments; `state` carries a
    block comment across lines."""
    out, i = [], 0
    while i < len(line):
        if state["block"]:
            j = line.find("*/", i)
            if j < 0:
                return "".join(out)
            state["block"], i = False, j + 2
        elif line.startswith("//", i):
            break
        elif line.startswith("/*", i):
            state["block"], i = True, i + 2
        elif line[i] == '"':
            i += 1
            while i < len(line) and line[i] != '"':
                i += 2 if line[i] == "\\" else 1
            i += 1
        elif line[i] == "'" and re.match(r"'(\\.|[^\\'])'", line[i:]):
            i += len(re.match(r"'(\\.|[^\\'])'", line[i:]).group(0))
        else:
            out.append(line[i])
            i += 1
    return "".join(out)


def functions(path):
    lines = path.read_text().splitlines()
    state = {"block": False}
    clean = [strip(l, state) for l in lines]
    for start, line in enumerate(clean):
        m = FN.match(line)
        if not m:
            continue
        depth, opened = 0, False
        for end in range(start, len(clean)):
            for ch in clean[end]:
                if ch == "{":
                    depth, opened = depth + 1, True
                elif ch == "}":
                    depth -= 1
                elif ch == ";" and not opened and depth == 0:
                    break
            else:
                if opened and depth == 0:
                    yield end - start + 1, m.group(7), start + 1
                    break
                continue
            break


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 10
    root = pathlib.Path(__file__).resolve().parent.parent
    found = []
    for path in root.rglob("*.rs"):
        rel = path.relative_to(root)
        parts = rel.parts
        if parts[0] in ("vendor", "target") or "tests" in parts:
            continue
        found += [(length, f"{rel}:{line}", name) for length, name, line in functions(path)]
    for length, place, name in sorted(found, reverse=True)[:n]:
        print(f"{length:5}  {name:32} {place}")


if __name__ == "__main__":
    main()
