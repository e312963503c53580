"""What `--live` costs the loop: `vrmap run` (the lab, physics, virtual CAN, bus.log and
run.mcap written) as today, with `--live` and no client, with `--live` and one Foxglove
WebSocket client on every topic or on every topic but the CAN frames', and unrecorded
(no recorder, no bus.log: so that what recording itself costs shows).

Run: python -m benchmarks.live [--runs N]   (prints; not a test)

The figures: the loop's wall time (result.json's `wall_time_s`), its CPU time (the main
thread's, where the loop runs: `Navigator.run` timed by this benchmark), and the run
process's CPU time (every thread's, the WebSocket server's too, start-up and outputs
included). On a shared 2-core machine the wall time moves with the other processes' load,
the loop's CPU time much less. Each configuration runs N times (default 5) in a process of
its own, the configurations alternated round by round; the medians and their ratios to
today's are printed. The client runs in this process, on the `websockets` package (the
test extras), and counts what it is sent against what run.mcap holds.
"""

from __future__ import annotations

import argparse
import functools
import json
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from mcap.reader import make_reader
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

CONFIGS = ("recorded", "live, no client", "live, every topic", "live, no /can",
           "unrecorded")
"""Today's run; --live with nobody connected; --live with a client on every topic, and on
every topic but the CAN frames' (/can/..., most of the messages: what a 3D and a plot
panel subscribe to); unrecorded (no recorder, no bus.log)."""
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def child(config: str, out: str) -> int:
    """`vrmap run --out OUT` as `config` runs it, the loop's CPU time (the main thread's,
    s) written to OUT/loop_cpu_s."""
    from vrmap.app import cli
    from vrmap.app.commands import common, run
    from vrmap.navigator import Navigator

    if config == "unrecorded":  # no recorder, no bus.log: benchmarks.sim's unrecorded loop
        run.drive_trial = functools.partial(common.drive_trial, record=False)
    navigate = Navigator.run

    def timed(self, *args, **kwargs):
        cpu = time.thread_time()
        try:
            return navigate(self, *args, **kwargs)
        finally:
            (Path(out) / "loop_cpu_s").write_text(f"{time.thread_time() - cpu}")

    Navigator.run = timed
    return cli.main(["run", "--out", out, *(["--live", "0"] if "live" in config else [])])


def subscribe(url: str, can: bool, counts: dict[str, float]) -> None:
    """A Foxglove WebSocket client on every topic the server advertises (but /can/... unless
    `can`), until the server stops; counts["messages"] and counts["bytes"] what it was
    sent, counts["cpu_s"] the CPU time it took."""
    cpu = time.thread_time()
    with connect(url, subprotocols=SUBPROTOCOLS, compression=None, open_timeout=60) as ws:
        try:
            while True:
                frame = ws.recv()
                if isinstance(frame, bytes):
                    counts["messages"] += 1
                    counts["bytes"] += len(frame)
                    continue
                message = json.loads(frame)
                if message["op"] == "advertise":
                    ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": c["id"], "channelId": c["id"]} for c in message["channels"]
                        if can or not c["topic"].startswith("/can/")]}))
        except ConnectionClosed:
            pass
    counts["cpu_s"] = time.thread_time() - cpu


def one_run(config: str, out: Path) -> tuple[dict[str, float], dict[str, float] | None]:
    """The figures of one run of `config` into `out` (the loop's wall and CPU time, the run
    process's CPU time, s), and what its client got."""
    cpu = _children_cpu()
    run = subprocess.Popen([sys.executable, "-m", "benchmarks.live", "--child", config,
                            str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                           text=True)
    counts, client = None, None
    if config.startswith("live, ") and config != "live, no client":
        while not (url := re.search(r"ws://\S+", line := run.stderr.readline())):
            if not line:
                raise SystemExit(f"{config}: the run announced no live view")
        counts = {"messages": 0, "bytes": 0}
        client = threading.Thread(target=subscribe,
                                  args=(url.group(), config == "live, every topic", counts))
        client.start()
    _, errors = run.communicate()
    if client is not None:
        client.join()
    if run.returncode != 0:
        raise SystemExit(f"{config}: exit {run.returncode}: {errors}")
    return {"loop wall": json.loads((out / "result.json").read_text())["wall_time_s"],
            "loop CPU": float((out / "loop_cpu_s").read_text()),
            "process CPU": _children_cpu() - cpu}, counts


def _children_cpu() -> float:
    """s of CPU (user + system) the waited-for child processes took."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def mcap_messages(path: Path) -> int:
    """How many messages an MCAP file holds."""
    with path.open("rb") as f:
        return make_reader(f).get_summary().statistics.message_count


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.live",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="runs of each (default 5)")
    parser.add_argument("--child", nargs=2, metavar=("CONFIG", "OUT"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        return child(*args.child)
    figures: dict[str, dict[str, list[float]]] = {c: {} for c in CONFIGS}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs):
            turn = i % len(CONFIGS)
            for config in CONFIGS[turn:] + CONFIGS[:turn]:  # each goes first in turn
                out = Path(tmp) / f"{CONFIGS.index(config)}-{i}"
                got, counts = one_run(config, out)
                for name, value in got.items():
                    figures[config].setdefault(name, []).append(value)
                seen = ""
                if counts is not None:
                    seen = (f"; the client got {counts['messages']} messages "
                            f"({counts['bytes'] / 1e6:.1f} MB) of run.mcap's "
                            f"{mcap_messages(out / 'run.mcap')} in {counts['cpu_s']:.2f} s CPU")
                print(f"  round {i + 1}, {config}: " + ", ".join(
                    f"{name} {value:.2f} s" for name, value in got.items()) + seen, flush=True)
    print(f"vrmap run (lab), medians of {args.runs} (s): the loop's wall time (result.json), "
          "its CPU time (the main thread's), the run process's CPU time (all threads)")
    for figure in figures["recorded"]:
        median = {c: statistics.median(figures[c][figure]) for c in CONFIGS}
        today = median["recorded"]
        for config in CONFIGS:
            m = median[config]
            print(f"  {figure:11s}  {config:17s} {m:6.2f}  x{m / today:.3f} of recorded "
                  f"({m - today:+.2f})")
        print(f"  {figure:11s}  recording costs {today - median['unrecorded']:+.2f}; live "
              + ", ".join(f"{c[6:]} {median[c] - today:+.2f}" for c in CONFIGS[1:4]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
