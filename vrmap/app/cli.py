"""The `vrmap` command line. Exit status: 0 reached, 1 not reached, 2 bad input."""

from __future__ import annotations

import argparse
import re
import sys

from firmware_proto.buses import BUSES
from robot.description import BUNDLED
from robot.localization import LOCALIZE
from robot.patterns import DEFAULT_SIZE, DEFAULT_SPEED, PATTERNS, UMBMARK_SIZE
from robot.world_files import BUILTINS, DEFAULT_CELL_SIZE, MAPS
from vrmap.app import live
from vrmap.app.batch import EXECUTORS
from vrmap.errors import VrmapError
from vrmap.params import PLANNERS, RunSettings

DEFAULTS = RunSettings()
SIMULATED = " | ".join(k.name for k in BUSES.values() if k.simulated(None))
SERVED = " | ".join(k.name for k in BUSES.values() if k.served_pty)
REAL = ("socketcan | serial --channel PORT | slcan --channel PORT | any python-can interface "
        "(a real base)")
"""The bus registry's names, for the --bus help."""


class Parser(argparse.ArgumentParser):
    """argparse that reports a usage error on one line and exits 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: {message}\n")


MISMATCH_HELP = ("the simulated robot differs from its URDF: none | typical | "
                 "radius=P,position=M,slip=S,cpr=N,lidar_yaw=RAD (physics mode; default "
                 "none; docs/your-robot.md)")


CALIBRATION_HELP = ("a calibration.json of vrmap drive --calibrate: the host's kinematics use "
                    "its wheel radii and positions (the simulated robot stays its URDF)")


def add_calibration(p: argparse.ArgumentParser) -> None:
    p.add_argument("--calibration", metavar="FILE.json", help=CALIBRATION_HELP)


POINT_OPTIONS = ("--start", "--goal")
NEGATIVE = re.compile(r"-[\d.]")


def attach_negative_points(argv: list[str]) -> list[str]:
    """`--start -1,1` as `--start=-1,1`: argparse takes a separate value that starts with '-'
    (unless it is a plain number) for an option."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1] in POINT_OPTIONS and NEGATIVE.match(arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def point(text: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y in metres, got {text!r}") from None
    return x, y


def add_world(p: argparse.ArgumentParser) -> None:
    p.add_argument("--world", default="lab",
                   help="vrmap-world/1 JSON, ROS map YAML, MovingAI .map, or a built-in "
                   f"name: {'|'.join((*BUILTINS, *MAPS))}")
    p.add_argument("--cell-size", type=float, default=DEFAULT_CELL_SIZE,
                   help=f"metres per MovingAI cell (default {DEFAULT_CELL_SIZE})")


def add_description(p: argparse.ArgumentParser, rho: bool = True) -> None:
    p.add_argument("--robot", metavar="FILE.urdf",
                   help="the robot's URDF, or a bundled robot's name: "
                        f"{', '.join(BUNDLED)} (default {BUNDLED[0]}; README \"Your robot\")")
    if rho:
        p.add_argument("--rho", type=float,
                       help="C-space radius, m (default: the robot's footprint radius + "
                            "clearance)")


def add_localize(p: argparse.ArgumentParser, default: str | None) -> None:
    p.add_argument("--localize", choices=LOCALIZE, default=default,
                   help="the pose a base with wheels navigates on: scans (odometry corrected "
                        "by scan matching), odometry, or truth (simulation only; default "
                        + (default or "scans, odometry for a robot without scanners") + ")")


def add_robot(p: argparse.ArgumentParser, mode: str = "physics",
              localize: str | None = None) -> None:
    add_description(p)
    add_localize(p, localize)
    p.add_argument("--mode", choices=("physics", "kinematic", "planar"), default=mode)
    p.add_argument("--bus", default="virtual", help=f"{SIMULATED} (simulated) or {REAL}")
    p.add_argument("--channel", help="bus channel, e.g. can0 or a pyserial URL")
    p.add_argument("--fault", help="fault injection, e.g. loss=0.05,delay=0.002")
    p.add_argument("--mismatch", metavar="SPEC", help=MISMATCH_HELP)
    add_calibration(p)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--gui", action="store_true", help="PyBullet window with the map drawn")


def add_live(p: argparse.ArgumentParser) -> None:
    p.add_argument("--live", nargs="?", type=live.address, const=(live.HOST, live.PORT),
                   metavar="[HOST:]PORT",
                   help="serve the run's topics to Foxglove as it drives, on "
                        f"ws://HOST:PORT (default {live.HOST}:{live.PORT}; port 0: any free)")


def add_planner(p: argparse.ArgumentParser, default: str) -> None:
    p.add_argument("--planner", choices=PLANNERS, default=default,
                   help=f"frontier: global search around the walls seen; rtastar: the "
                        f"paper's Real-Time A* (default {default})")


def add_batch(p: argparse.ArgumentParser) -> None:
    p.add_argument("--executor", choices=EXECUTORS, default="local",
                   help="local: processes on this machine; dask: a Dask cluster "
                        "(pip install 'vrmap[cluster]')")
    p.add_argument("--address", help="dask: join the scheduler here (tcp://HOST:PORT) "
                                     "instead of starting a local cluster")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: number of cores)")
    p.add_argument("--resume", action="store_true",
                   help="keep the trials already recorded in --out, run the rest")
    p.add_argument("--time-budget", type=float, default=None, metavar="S",
                   help="wall-clock seconds a trial may take before it is recorded as failed")


def build_parser() -> Parser:
    parser = Parser(prog="vrmap", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    parser.commands = sub.choices

    run = sub.add_parser("run", help="drive to a goal while building the map")
    add_world(run)
    run.add_argument("--start", type=point, help="X,Y (default: the world's start)")
    run.add_argument("--goal", type=point, help="X,Y (default: the world's goal)")
    run.add_argument("--map", dest="map_in", help="start from this saved map")
    run.add_argument("--save-map", help="also write the grown map here")
    for name, default in (("rmin", 0.30), ("rmax", 4.0), ("rth", 0.04)):
        run.add_argument(f"--{name}", type=float, help=f"metres (default {default})")
    run.add_argument("--depth", type=int, help="RTA* look-ahead depth (default 0)")
    run.add_argument("--max-moves", type=int, help=f"default {DEFAULTS.max_moves}")
    add_planner(run, PLANNERS[0])
    add_robot(run)
    run.add_argument("--lidar", metavar="PORTS",
                     help="real base: the scanners' pyserial URLs, comma-separated, in the "
                          "URDF's scanner order (e.g. /dev/ttyACM0,/dev/ttyACM1)")
    run.add_argument("--heartbeat-ms", type=float, metavar="MS",
                     help="real controllers' heartbeat period (default: the URDF's "
                          "heartbeat_period param, 100 ms)")
    run.add_argument("--hil", action="store_true",
                     help="hardware in the loop: the real wheel controllers on --bus/--channel "
                          "drive a simulated base in --world")
    run.add_argument("--animate", action="store_true", help="also write run.gif")
    add_live(run)
    run.add_argument("--out", default="vrmap-out")

    trials = sub.add_parser("trials", help="the paper's three-trial experiment, map kept")
    add_world(trials)
    add_robot(trials, localize="truth")
    add_planner(trials, "rtastar")
    trials.add_argument("--out", default="vrmap-out")

    sweep = sub.add_parser("sweep", help="the paper's Tables 2 and 3 on the narrow world")
    which = sweep.add_mutually_exclusive_group()
    which.add_argument("--case", nargs="+", action="extend", metavar="CASE",
                       help="one or more of 1-1 ... 2-3")
    which.add_argument("--all", action="store_true", help="every case (the default)")
    sweep.add_argument("--trials", type=int, default=100)
    sweep.add_argument("--mode", choices=("physics", "kinematic"), default="kinematic")
    add_description(sweep)
    sweep.add_argument("--mismatch", metavar="SPEC", help=MISMATCH_HELP)
    add_localize(sweep, "truth")
    add_calibration(sweep)
    sweep.add_argument("--seed", type=int, default=0)
    add_batch(sweep)
    add_planner(sweep, "rtastar")
    sweep.add_argument("--out", default="vrmap-out")

    serve = sub.add_parser("serve", help="the simulated robot on the wall clock, for host "
                                         "software in other processes")
    add_world(serve)
    add_description(serve)
    serve.add_argument("--start", type=point, help="X,Y (default: the world's start)")
    serve.add_argument("--bus", default="slcan",
                       help=f"{SERVED} (a pty of their own without --channel) | socketcan "
                            "--channel vcan0 | any python-can interface")
    serve.add_argument("--channel", help="put the controllers on this bus or port instead")
    serve.add_argument("--duration", type=float, metavar="S", help="stop after S s")
    serve.add_argument("--bench", action="store_true",
                       help="hold the robot above the floor, wheels spinning free (the "
                            "controllers on a bench, e.g. for another process's --hil)")
    serve.add_argument("--watchdog", type=float, default=0.5, metavar="S",
                       help="controllers' watchdog timeout, s (0: off; default 0.5)")
    serve.add_argument("--heartbeat-ms", type=float, metavar="MS",
                       help="heartbeat period (default: the URDF's heartbeat_period param, "
                            "100 ms)")
    serve.add_argument("--encoder-ms", type=float, default=10.0, metavar="MS",
                       help="encoder estimates period (0: on request only; default 10)")
    serve.add_argument("--fault", help="fault injection, e.g. silent=1@20 or loss=0.01")
    serve.add_argument("--mismatch", metavar="SPEC", help=MISMATCH_HELP)
    serve.add_argument("--seed", type=int, default=0)
    serve.add_argument("--out", default="vrmap-out")
    serve.add_argument("--state", metavar="DIR",
                       help="the emulated controllers' saved configuration, kept across "
                            "serves (default: OUT/odrive-state)")
    add_live(serve)

    study = sub.add_parser("study", help="trials over worlds, robots, planners and parameter "
                                         "grids, from a TOML file")
    study.add_argument("study_file", metavar="STUDY.toml")
    add_batch(study)
    study.add_argument("--out", default="vrmap-out")

    show = sub.add_parser("show", help="draw a saved map")
    show.add_argument("map_file", metavar="MAP.json")
    show.add_argument("--out", help="PNG (default: beside the map)")
    show.add_argument("--geojson", help="also export GeoJSON here")

    check = sub.add_parser("check", help="validate a world, map or robot (.urdf) file")
    check.add_argument("file", metavar="FILE")
    add_description(check)

    drive = sub.add_parser("drive", help="drive a test pattern: check kinematics and tracking")
    which = drive.add_mutually_exclusive_group(required=True)
    which.add_argument("--pattern", choices=PATTERNS)
    which.add_argument("--calibrate", action="store_true",
                       help="drive spins and lines, fit each wheel's radius and position")
    drive.add_argument("--size", type=float, metavar="M",
                       help=f"m: square side, circle diameter, line length (default "
                            f"{DEFAULT_SIZE:g}; umbmark {UMBMARK_SIZE:g})")
    drive.add_argument("--speed", type=float, default=DEFAULT_SPEED, metavar="V",
                       help=f"m/s; for spin the wheels' speed (default {DEFAULT_SPEED:g})")
    add_description(drive, rho=False)
    drive.add_argument("--bus", default="virtual", help=f"{SIMULATED} (simulated) or {REAL}")
    drive.add_argument("--channel", help="bus channel, e.g. can0 or a pyserial URL")
    drive.add_argument("--heartbeat-ms", type=float, metavar="MS",
                       help="real controllers' heartbeat period (default: the URDF's "
                            "heartbeat_period param, 100 ms)")
    drive.add_argument("--hil", action="store_true",
                       help="hardware in the loop: real controllers, a simulated base")
    drive.add_argument("--fault", help="fault injection (simulation), e.g. loss=0.05")
    drive.add_argument("--mismatch", metavar="SPEC", help=MISMATCH_HELP)
    add_calibration(drive)
    drive.add_argument("--seed", type=int, default=0)
    drive.add_argument("--measured-dx", type=float, metavar="M",
                       help="real base, --calibrate: measured line length, m")
    drive.add_argument("--measured-dtheta", type=float, metavar="RAD",
                       help="real base, --calibrate: measured spin angle, rad")
    drive.add_argument("--measured-return", metavar="CW_X,CW_Y,CCW_X,CCW_Y",
                       help="real base, --pattern umbmark: each square's measured return "
                            "error, m, in its start frame (x forward, y left)")
    add_live(drive)
    drive.add_argument("--out", default="vrmap-out")
    return parser


FIELD_DESTS = {"heartbeat_period": "heartbeat_ms", "encoder_period": "encoder_ms"}
"""Option fields set by a flag of another name (a period in s, given in ms)."""


def error_line(error: VrmapError, parser: argparse.ArgumentParser,
               args: argparse.Namespace) -> str:
    """The one line a command prints for `error`, in the command line's words: the
    command's prog (`vrmap run`), its setting named by the flag that sets it, and a file or
    port it names led by the flag that gave it."""
    flags = {a.dest: a.option_strings[-1] for a in parser._actions if a.option_strings}
    dest = FIELD_DESTS.get(error.setting, error.setting)
    setting = flags.get(dest, error.setting) if error.setting else None
    given = None
    if error.source is not None:
        for dest, flag in flags.items():
            value = getattr(args, dest, None)
            if isinstance(value, str) and error.source in (value, *value.split(",")):
                given = flag if flag.startswith("-") else None
                break
    return ": ".join(p for p in (parser.prog, given, error.source, setting, error.why) if p)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(
        attach_negative_points(sys.argv[1:] if argv is None else list(argv)))
    if unknown:  # reported by the command's parser, so the line starts `vrmap COMMAND:`
        parser.commands[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
    from vrmap.app.commands import dispatch  # the wiring: imports the robot and the bus

    try:
        return dispatch(args)
    except VrmapError as e:
        print(error_line(e, parser.commands[args.command], args), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"vrmap {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
