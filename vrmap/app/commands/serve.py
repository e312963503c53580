"""`vrmap serve`: the simulated robot on the wall clock, for host software in other processes.

Prints one JSON line on stdout when ready (bus, channel, lidar ports, start, node ids, and
`endpoints`: OUT/flat_endpoints.json, the emulated ODrive firmware's endpoints in ODrive's
format, for parameter access over CAN),
serves until SIGINT/SIGTERM or --duration, then writes serve.json (the true pose track,
the controllers' state changes, the frames seen, the timing of the loop), bus.log and
run.mcap (vrmap.app.recording: the true pose and wheel speeds at the track's rate, every scan
a host asked for, every frame on the host's link; with --live, served to Foxglove as it
goes, `vrmap.app.live`). serve.json's `track` rows are
(t s, x m, y m, yaw rad) of base_link in the map, yaw continuous (unwrapped, as in
`vrmap drive`'s drive.csv): a robot that turned twice reads about 4 pi, not a saw tooth
in [-pi, pi].

One serve per --out directory and per pty: a serve holds a lock on OUT/.vrmap-serve.lock
and claims each pty it serves (`vrmap.app.locks`) for its lifetime; a second serve into
the same --out, or given one of those ptys as its --channel (its controllers, with the
same node ids, would answer on the first one's bus), is refused, naming the other's pid.

The controllers' saved configuration (save_configuration, Reboot 1; erase_configuration,
Reboot 2) lives in --state DIR (default OUT/odrive-state, `robot.firmware_state`): a serve
started with the same DIR boots them with it. A state file that cannot be used is refused
in one line naming the file and field (exit 2), and left untouched.
"""

from __future__ import annotations

import json
import math
import signal
import sys
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import replace
from pathlib import Path

import numpy as np

from firmware_proto.endpoints import flat_endpoints
from robot.description import load_robot
from robot.serve import ServeOptions, Server, open_server
from vrmap.app.commands.common import (
    TWIN,
    check_point,
    check_seed,
    params_from,
    recording,
    world_from,
)
from vrmap.app.locks import Claim, Claimed, pty_claim, pty_holder
from vrmap.app.recording import Recorder
from vrmap.atomic import atomic_path, write_json
from vrmap.errors import SettingError

OUT_LOCK = ".vrmap-serve.lock"
"""The lock file a serve holds in its --out directory while it runs."""
STATE = "odrive-state"
"""The folder in --out of the controllers' saved configuration unless --state says."""
ENDPOINTS = "flat_endpoints.json"
"""The emulated firmware's endpoints, in ODrive's format, written into --out."""


def main(args) -> int:
    check_seed(args)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise SettingError(f"must be > 0, got {args.duration:g}", setting="duration",
                           value=args.duration)
    options = serve_options(args)
    _check_channel(args.channel)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        with Claim(out / OUT_LOCK):
            return _serve(args, options, out)
    except Claimed as e:
        if e.path.parent == out:
            raise SettingError(f"{out} is being written by another vrmap serve "
                               f"(pid {e.pid or 'unknown'}); give another --out", setting="out",
                               value=args.out) from None
        raise SettingError(f"{e.path} (the claim on a pty this serve opened) is held by "
                           f"pid {e.pid}", setting="channel", value=args.channel) from None


def serve_options(args, **fixed) -> ServeOptions:
    """The serve options the command line's arguments give (`fixed`: more ServeOptions
    fields, or others than the arguments give). Raises SettingError (or another
    VrmapError) naming the option field."""
    world = world_from(args)
    robot = load_robot(args.robot)
    start = check_point(world, args.start or world.start, params_from(args, robot).rho,
                        "start")
    return ServeOptions(world=world, start=start, bus=args.bus, channel=args.channel,
                        seed=args.seed, watchdog=args.watchdog, robot=robot,
                        heartbeat_period=None if args.heartbeat_ms is None
                        else args.heartbeat_ms / 1000.0,
                        encoder_period=args.encoder_ms / 1000.0, fault=args.fault,
                        mismatch=TWIN if args.mismatch is None else args.mismatch,
                        bench=args.bench, **{"state": Path(args.state) if args.state
                                             else Path(args.out) / STATE, **fixed})


def _check_channel(channel: str | None) -> None:
    """Refuse a channel that another vrmap serve serves as a pty of its own."""
    if not channel:
        return
    pid = pty_holder(channel)
    if pid is not None:
        raise SettingError(f"{channel} is served by another vrmap serve (pid {pid}); its "
                           "controllers have the same node ids, serving them again would "
                           "flood its bus (point the host at it instead)",
                           setting="channel", value=channel)


def own_ptys(options: ServeOptions, served) -> list[str]:
    """The ptys this serve opened: its scanners', and its bus's when the bus registry
    serves that bus on a pty of its own (no channel given)."""
    paths = list(served.lidar)
    if options.bus_kind.served_pty and not options.channel:
        paths.append(served.channel)
    return paths


def continuous_yaw(track: list[list[float]]) -> list[list[float]]:
    """`track` rows (t, x, y, yaw) with yaw unwrapped over the rows (continuous)."""
    if not track:
        return []
    rows = np.array(track, dtype=float)
    rows[:, 3] = np.unwrap(rows[:, 3])
    return rows.tolist()


def _serve(args, options: ServeOptions, out: Path) -> int:
    world, robot = options.world, options.description
    stop = {"signal": None}

    def on_signal(signum, _frame) -> None:
        stop["signal"] = signal.Signals(signum).name

    with recording(out, robot, args.live) as (log, recorder):
        served = open_server(replace(options, bus_log=log), bus_tap=recorder.can_frame,
                             scan_tap=recorder.laser)
        try:
            # released before the ptys close: the kernel may give one to the next serve
            with ExitStack() as claims:
                for path in own_ptys(options, served):
                    claims.enter_context(pty_claim(path))
                recorder.world(0.0, world.bounds, world.obstacles)
                served.server.observer = sampler(recorder, served.server)
                write_endpoints(out / ENDPOINTS)
                served.endpoints = str((out / ENDPOINTS).resolve())
                for signum in (signal.SIGINT, signal.SIGTERM):
                    signal.signal(signum, on_signal)
                print(json.dumps(served.ready_line()), flush=True)
                report = served.server.run(lambda: stop["signal"] is not None, args.duration)
        finally:
            served.close()
    doc = {"format": "vrmap-serve/1", "world": world.name, **served.ready_line(),
           "ended_by": stop["signal"] or "duration", "unix_t0": served.server.unix_t0,
           "robot": robot.name, "bench": args.bench, "watchdog_s": args.watchdog,
           "heartbeat_ms": options.heartbeat_period * 1000.0, "encoder_ms": args.encoder_ms,
           "frames": served.frames(), "timing": report.timing(), "events": report.events,
           "track": continuous_yaw(report.track)}
    if options.drawn is not None:
        doc["mismatch"] = options.drawn.to_dict()
    write_json(out / "serve.json", doc)
    t = report.timing()
    print(f"served {t['wall_s']:.1f} s: {t['ticks']} physics ticks, lag behind the wall clock "
          f"median {t['lag_ms_median']:.2f} ms, max {t['lag_ms_max']:.1f} ms, CPU "
          f"{t['cpu_percent']:.0f} %; wrote {out}/serve.json, run.mcap, bus.log",
          file=sys.stderr)
    return 0


def write_endpoints(path: Path) -> None:
    """The emulated firmware's flat_endpoints.json (firmware_proto.endpoints), indented as
    ODrive's, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(flat_endpoints(), indent=4) + "\n")


def sampler(recorder: Recorder, server: Server) -> Callable[[float], None]:
    """A Server observer: the robot's true pose and every wheel's commanded (the host's
    input_vel) and measured speed, rad/s, to `recorder` at serve time t."""

    def sample(t: float) -> None:
        recorder.pose(t, server.sim.pose())
        recorder.wheels(t, [c.input_vel * math.tau for c in server.wheels.controllers],
                        [c.motor.velocity() for c in server.wheels.controllers])

    return sample
