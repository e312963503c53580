"""cProfile the frontier planner's runs of the comparison, with D* Lite's CPU beside them.

    python -m benchmarks.profile [--worlds lab,large,den101d] [--pairs 5] [--out FILE]

Runs the `vrmap` contender (the frontier planner) of `benchmarks.compare` on the first
--pairs seeded pairs of each world under cProfile, and `dstar-lite` on the same pairs
outside it; prints each run's planning CPU (s; the profiler's overhead included for
vrmap) and writes the profile's top entries by own time and by cumulative time to --out
(default: standard output), its files named from the repository or the import path.
PyBullet's ray casting (`scan`) is in the profile but not in the planning CPU.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import sys
from pathlib import Path

import numpy as np

from benchmarks import contenders as C
from benchmarks.pairs import WORLDS, make_pairs
from robot.description import load_robot
from vrmap.params import BUILTIN_RHO

ROOT = Path(__file__).resolve().parents[1]


def relative(text: str) -> str:
    """`text` with the files named from the repository or the import path they were found
    on, not from this machine's directories (the longest prefix first: site-packages
    lies in the repository's .venv)."""
    for prefix in sorted({str(ROOT), *filter(None, sys.path)}, key=len, reverse=True):
        text = text.replace(prefix.rstrip("/") + "/", "")
    return text


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.profile",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--worlds", default="lab,large,den101d")
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    specs = {w.key: w for w in WORLDS}
    robot = load_robot(None)
    profile = cProfile.Profile()
    for key in args.worlds.split(","):
        ws = specs[key]
        pairs = make_pairs(ws, args.pairs, BUILTIN_RHO)
        setup = C.Setup(ws.key, ws.load(), pairs[0].start, robot, BUILTIN_RHO)
        frontier, dstar = [], []
        for pair in pairs:
            profile.enable()
            a = C.run(setup, pair, "vrmap")
            profile.disable()
            b = C.run(setup, pair, "dstar-lite")
            frontier.append(a.cpu_s)
            dstar.append(b.cpu_s)
            print(f"{key} pair {pair.index}: vrmap {a.status} {a.moves} moves {a.cpu_s:.3f} s, "
                  f"dstar-lite {b.status} {b.cpu_s:.3f} s", flush=True)
        print(f"{key}: median CPU vrmap {np.median(frontier):.3f} s, dstar-lite "
              f"{np.median(dstar):.3f} s, ratio {np.median(dstar) / np.median(frontier):.2f}")
    text = io.StringIO()
    stats = pstats.Stats(profile, stream=text)
    stats.sort_stats("tottime").print_stats(40)
    stats.sort_stats("cumulative").print_stats(60)
    if args.out:
        with open(args.out, "w") as f:
            f.write(relative(text.getvalue()))
    else:
        print(relative(text.getvalue()))


if __name__ == "__main__":
    main()
