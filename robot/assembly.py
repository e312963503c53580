"""Build every base the navigator or a drive test runs on, from one typed `BaseOptions`.

`open_base(world, start, options)` returns a `Stack` holding a `vrmap.base.Base`:

- `planar`: `vrmap.planar.PlanarBase`, exact 2-D ray casting on the world's polygons,
  moves by placement. No PyBullet, no bus.
- `kinematic`: `KinematicBase`, the PyBullet world (rays from `rayTestBatch`), the robot
  placed at each target. No bus.
- `physics`: `PhysicsBase` whose wheels are `BusWheels`: WheelDriver -> transport -> one
  emulated `WheelController` per wheel (its motor the wheel's PyBullet joint) -> joints ->
  contact -> the base moves. It all runs on the simulated clock in one thread, one physics
  tick servicing driver, bus and controllers, so the same world and seed give the same run.
- `hardware`: `robot.real_base.HardwareBase`, external wheel controllers (real ODrives, or
  controllers another thread or process runs) and real scanners, on the wall clock.
  Chosen when the bus reaches real controllers, or when `controllers="external"`.
- `hil` (hardware in the loop, `hil=True`): a HardwareBase on external controllers whose
  surroundings are simulated (`robot.hil`): the simulated base's wheels follow the
  velocities the controllers report, the physics keeps pace with the wall clock, the
  scans come from the simulated scanners at the true pose.

Every base with wheels runs the one control loop (`robot.control_loop`); the stack says
what it has (`Stack.rig`, `Stack.wheels`, `Stack.sim`), so callers need not switch on
kinds. Which bus is simulated is the bus registry's word (`firmware_proto.buses`):
`virtual` (python-can's in-process bus; a channel of its own per stack unless `channel`
is given, so stacks coexist; the controllers behind one connection to it, a
`firmware_proto.transport.LocalBus` with that uplink, as CAN nodes that see each other's
frames) and `serial` without a channel (an `InProcessPty` pair: the
driver on the slave side through pyserial, the controllers on the master behind a
`firmware_proto.multidrop.MultidropDemux`, as on a multi-drop line). Any other bus
(`socketcan`, `serial` with a port, another python-can interface) reaches real
controllers (`BaseOptions.external`). The simulated robot's emulated controllers, and the
faults scheduled for them, are built in one place, `emulate_wheels`, for `open_base` and
`robot.serve` alike.

`bus_log` records every frame as the host's adapter saw it (beneath injected faults), in
candump format; `bus_tap` is handed the same frames as python-can Messages stamped with
`Stack.clock` (a run's Foxglove recorder). `fault` is a `firmware_proto.faults` spec
applied on the simulated clock. `mismatch` is a `robot.mismatch` spec: the simulated
robot differs from its description by what it draws (from `seed`), in physics mode only.
`calibration` is a calibration file (`robot.calibration_file`): every kinematics the host
computes with (`BaseOptions.kinematics`) has its wheel radii and positions, while the
simulated robot stays its description (and mismatch).
Every error is a `vrmap.errors.VrmapError` naming the setting by its option field (`mode`,
`bus`, `channel`, `fault`, `mismatch`, `gui`, `lidar`, `heartbeat_period`; a calibration
file's problems name the file and its field), never a command-line flag.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np

from firmware_proto.buses import BusKind, bus_kind
from firmware_proto.controller import ControllerConfig, WheelController
from firmware_proto.faults import ControllerFaults, FaultSpec, FaultyTransport, parse_fault_spec
from firmware_proto.multidrop import MultidropDemux
from firmware_proto.ptys import InProcessPty
from firmware_proto.transport import LocalBus, SerialTransport, Transport
from robot.calibration_file import load_calibration
from robot.control_loop import Rig
from robot.description import RobotDescription, load_robot
from robot.hil import SimulatedSurroundings, WheelFollower
from robot.kinematics import OmniKinematics, WheelGeometry
from robot.localization import check_localize
from robot.mismatch import Mismatch, draw, parse_mismatch_spec
from robot.odrive_driver import BusWheels, DriveConfig, DriveState, WheelDriver, wall_clock
from robot.real_base import HardwareBase, RealSurroundings, sensor_poses
from robot.sim import Simulator, gui_problem
from robot.sim_bases import JointMotor, KinematicBase, PhysicsBase
from robot.sim_lidar import SimLidar
from robot.urg import Urg
from robot.world import World
from robot.world_files import load_world
from vrmap.base import Base
from vrmap.errors import DriveError, SettingError
from vrmap.planar import BeamLayout, PlanarBase

MODES = ("physics", "kinematic", "planar")
"""Simulated bases, most faithful first."""
CONTROLLERS = ("auto", "emulated", "external")
STARTUP_ATTEMPTS = 8
"""Driver start-ups tried before giving up: on a lossy bus one lost Set_Axis_State or a
few lost heartbeats fail an attempt."""
STARTUP_HEARTBEATS = 3
"""Heartbeat periods per start-up attempt."""
EXTERNAL_STARTUP_TIMEOUT = 3.0
"""s external controllers get to confirm closed loop: an ODrive takes milliseconds, but a
host on a busy machine behind a USB adapter may read its heartbeats late."""
_VIRTUAL_CHANNELS = itertools.count()
"""Virtual buses are in-process: a counter keeps coexisting stacks apart, deterministically."""


@dataclass(frozen=True)
class BaseOptions:
    """How to build a base. Checked once, on construction: a SettingError names the
    option field. What follows from the fields is worked out then too: `description`,
    `faults`, `bus_kind`, `external`, `kind`, and `heartbeat_period` resolved.

    mode: planar | kinematic | physics (simulation only); bus, channel: the wheel bus;
    fault: a fault spec (simulated bus); seed: sensor noise and faults; gui: a PyBullet
    window; lidar: the scanners' pyserial URLs of a real base, in the robot's scanner
    order (a real base for navigation needs them; a drive test does not); robot: the
    robot's URDF (docs/your-robot.md; None: the built-in robot) or a RobotDescription
    already read, the one source of its geometry, node ids and scanners; controllers:
    "emulated" (vrmap runs them, on the simulated clock), "external" (somebody else's, on
    the wall clock) or "auto" (external if the bus reaches real controllers); hil: the
    external controllers drive a simulated base (hardware in the loop);
    heartbeat_period: the controllers' heartbeat period, s (ODrive's
    heartbeat_msg_rate_ms; a node silent for three of them is lost; None: the URDF's
    `heartbeat_period` param, which it then reads); mismatch: a `robot.mismatch` spec
    (None or "none": the simulated robot is its description), drawn from `seed`;
    calibration: a calibration file (`robot.calibration_file`; None: the URDF's wheels).
    """

    mode: str = "physics"
    bus: str = "virtual"
    channel: str | None = None
    fault: str | None = None
    seed: int = 0
    gui: bool = False
    lidar: tuple[str, ...] = ()
    robot: Path | str | RobotDescription | None = None
    controllers: str = "auto"
    hil: bool = False
    heartbeat_period: float | None = None
    mismatch: str | None = None
    localize: str | None = None
    calibration: Path | str | None = None
    description: RobotDescription = field(init=False, repr=False, compare=False)
    """The robot read from `robot` (a RobotError for a URDF that cannot drive)."""
    faults: FaultSpec | None = field(init=False, repr=False, compare=False)
    """The parsed fault spec, None for none (a FaultSpecError for a bad one)."""
    bus_kind: BusKind = field(init=False, repr=False, compare=False)
    """The bus registry's entry for `bus`."""
    external: bool = field(init=False, repr=False, compare=False)
    """True if the wheel controllers are somebody else's: real ones, or emulated by
    another thread or process."""
    kind: str = field(init=False, repr=False, compare=False)
    """The base `open_base` builds: hil, hardware, physics, kinematic or planar."""
    drawn: Mismatch | None = field(init=False, repr=False, compare=False)
    """The mismatch drawn for this robot and seed, None for none (a MismatchSpecError for
    a bad spec, a SettingError where there are no simulated wheels)."""
    localization: str = field(init=False, repr=False, compare=False)
    """What the base believes its pose is (`robot.localization`): `localize`, or by
    default scans (odometry for a robot without scanners); truth for a placed robot
    (kinematic, planar), which has no wheels to estimate from."""
    kinematics: OmniKinematics = field(init=False, repr=False, compare=False)
    """What the host computes with: the description's wheels, calibrated by `calibration`
    if given (a FileFormatError naming the file for one that cannot be used, or is of
    another robot)."""

    def __post_init__(self) -> None:
        robot = self.robot if isinstance(self.robot, RobotDescription) else load_robot(self.robot)
        self._set("description", robot)
        geometry = WheelGeometry.from_robot(robot)
        if self.calibration is not None:
            geometry = load_calibration(self.calibration, robot).geometry(geometry)
        self._set("kinematics", OmniKinematics(geometry))
        spec = parse_mismatch_spec(self.mismatch)
        self._set("drawn", None)
        if self.controllers not in CONTROLLERS:
            raise SettingError(f"unknown controllers {self.controllers!r} "
                               f"({', '.join(CONTROLLERS)})", setting="controllers")
        if self.mode not in MODES:
            raise SettingError(f"unknown mode {self.mode!r} ({', '.join(MODES)})",
                               setting="mode", value=self.mode)
        self._set("bus_kind", bus_kind(self.bus))
        self._set("heartbeat_period", heartbeat(self.heartbeat_period, robot))
        external = (not self.bus_kind.simulated(self.channel) if self.controllers == "auto"
                    else self.controllers == "external")
        self._set("external", external)
        self._set("kind", "hil" if self.hil else "hardware" if external else self.mode)
        self._set("localization", _localization(self.localize, self.kind, robot))
        if self.hil and not external:
            raise SettingError(f"hardware in the loop needs external wheel controllers on a "
                               f"real bus (socketcan can0, slcan PORT, ...), not {self.bus}",
                               setting="hil")
        if self.hil and self.lidar:
            raise SettingError("hardware in the loop scans with the simulated scanners",
                               setting="lidar")
        if external:
            for name, given in (("mode", self.mode != "physics"), ("fault", self.fault),
                                ("mismatch", spec.active), ("gui", self.gui)):
                if given:
                    raise SettingError("only for the simulator, not on a real base",
                                       setting=name)
            self._set("faults", None)
            links = [s.link for s in robot.scanners]
            if self.lidar and (len(self.lidar) != len(links) or not all(self.lidar)):
                raise SettingError(f"expected {len(links)} scanner port"
                                   f"{'s' if len(links) > 1 else ''} ({', '.join(links)}), "
                                   f"got {','.join(self.lidar)!r}", setting="lidar")
            return
        if self.lidar:
            raise SettingError("only on a real base; the simulator casts its own rays",
                               setting="lidar")
        if not self.bus_kind.simulated(None):
            raise SettingError(f"{self.bus} reaches real wheel controllers, which cannot turn "
                               "simulated wheels; the simulator needs the virtual or serial bus",
                               setting="bus", value=self.bus)
        self._set("faults", fault_spec(self.fault))
        if self.mode != "physics" and self.faults is not None:
            raise SettingError(f"{self.mode} mode has no bus to fault (use physics mode)",
                               setting="fault")
        if self.mode != "physics" and spec.active:
            raise SettingError(f"{self.mode} mode has no wheels (the robot is placed), so no "
                               "mismatch to simulate (use physics mode)", setting="mismatch")
        if spec.active:
            self._set("drawn", draw(spec, robot, self.seed))
        if self.mode == "planar" and self.gui:
            raise SettingError("planar mode has no PyBullet window", setting="gui")
        if self.gui and (problem := gui_problem()):
            raise SettingError(problem, setting="gui")

    def _set(self, name: str, value: object) -> None:
        object.__setattr__(self, name, value)


def _localization(localize: str | None, kind: str, robot: RobotDescription) -> str:
    """The pose source of a `kind` base of `robot` (BaseOptions.localization)."""
    if kind in ("kinematic", "planar"):
        if localize not in (None, "truth"):
            raise SettingError(f"{kind} mode places the robot: there are no wheels to "
                               "estimate its pose from (use physics mode)",
                               setting="localize", value=localize)
        return "truth"
    if localize is None:
        return "scans" if robot.scanners else "odometry"
    return check_localize(localize, simulated=kind != "hardware",
                          scanners=len(robot.scanners))


def heartbeat(period: float | None, robot: RobotDescription) -> float:
    """The controllers' heartbeat period, s: `period`, else the URDF's `heartbeat_period`
    param. Raises SettingError (setting "heartbeat_period") unless it is > 0."""
    if period is None:
        return robot.settings["heartbeat_period"]
    if not (math.isfinite(period) and period > 0):
        raise SettingError(f"must be > 0 s, got {period:g}", setting="heartbeat_period",
                           value=period)
    return float(period)


def fault_spec(text: str | None) -> FaultSpec | None:
    """The parsed fault spec `text`, None for none (or one that injects nothing).
    Raises FaultSpecError (setting "fault")."""
    if text is None:
        return None
    spec = parse_fault_spec(text)
    return None if spec == FaultSpec() else spec


@dataclass
class Stack:
    """What open_base built. A context manager; `close` is idempotent and stops the wheels
    before releasing bus, ports, recording and simulator."""

    base: Base
    sim: Simulator | None
    bus_log: Path | None
    wheels: BusWheels | None = None
    """Physics mode: the driver and the emulated controllers; else None."""
    _resources: ExitStack = field(default_factory=ExitStack, repr=False)

    @property
    def rig(self) -> Rig | None:
        """The control loop's rig of a base with wheels (physics, hardware, hil), else None."""
        return getattr(self.base, "rig", None)

    def reset(self, x: float, y: float, yaw: float = 0.0, seed=None) -> None:
        """Between trials: place the robot at (x, y, yaw) (map frame, m, rad; simulator
        only), zero the wheels and keep the bus up (restart the driver if it faulted).
        `seed` (anything numpy's default_rng takes) restarts the sensor noise, so a trial
        scans the same whatever ran before it. Raises DriveError if the wheels do not
        come back."""
        if isinstance(self.base, PlanarBase):
            self.base.place(x, y, yaw, seed)
            return
        if seed is not None and self.sim is not None:
            self.sim.rng = np.random.default_rng(seed)
        if self.wheels is not None:
            self.wheels.command(np.zeros(len(self.wheels.driver.config.node_ids)))
        if self.sim is not None:
            self.sim.set_pose(x, y, yaw)
        if isinstance(self.base, PhysicsBase | KinematicBase):
            self.base.yaw = yaw
        if self.wheels is not None and not self.wheels.driver.ready:
            _bring_up(self.wheels, self.sim)

    def clock(self) -> float:
        """Now, s, on the clock a run is recorded with: the simulated time in physics mode
        (from the simulator's start, so the wheels' bring-up is in it), else the base's own
        (simulated, or wall time since the base was created)."""
        return self.sim.time if self.wheels is not None else self.base.sim_time()

    def close(self) -> None:
        """Stop the wheels, then close everything (flushing the bus log)."""
        self._resources.close()

    def __enter__(self) -> Stack:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_base(world: World | str, start: tuple[float, float] | None = None,
              options: BaseOptions = BaseOptions(), *,
              bus_log: Path | str | None = None,
              bus_tap: Callable[[can.Message], object] | None = None,
              scans: bool = True) -> Stack:
    """The base `options` describe, standing at `start` (map frame, m; default
    world.start) facing +x. Physics: the wheels are up (closed loop) on return; hardware:
    the scanners answer (unless `scans` is False: a drive test) and the wheels are up.
    `bus_log` is written where there is a bus. Raises SettingError for a bad option,
    BusError if the bus does not open, SensorError for a scanner, DriveError if the
    wheels do not come up; whatever was opened is closed again."""
    world = load_world(world) if isinstance(world, str) else world
    start = world.start if start is None else start
    if start is None:
        raise SettingError(f"{world.name} has no default start", setting="start")
    log = Path(bus_log) if bus_log is not None else None
    if options.kind == "hardware":
        return _hardware_stack(start, options, log, bus_tap, scans)
    if options.kind == "hil":
        return _hil_stack(world, start, options, log, bus_tap)
    if options.kind == "planar":
        return Stack(PlanarBase(world.obstacles, world.bounds, start, seed=options.seed,
                                layout=BeamLayout.of(options.description)), None, None)
    return _sim_stack(world, start, options, log, bus_tap, scans)


def _scanless(localization: str, scans: bool) -> str:
    """The pose source of a base that does (`scans`) or does not (a drive test) scan."""
    return localization if scans or localization != "scans" else "odometry"


def open_wheels(options: BaseOptions) -> WheelDriver:
    """A WheelDriver for the robot's external wheel controllers (its node ids, current
    limit and heartbeat period) on options.bus/channel (a CAN bus without a channel: the
    description's), started (closed loop confirmed by heartbeats) on the wall clock; the
    caller ticks it with time.monotonic() and closes `driver.transport`. Raises
    SettingError if the options do not name external controllers, BusError if the bus
    does not open, DriveError (transport closed) if the controllers do not come up."""
    if not options.external:
        raise SettingError("no external wheel controllers on this bus", setting="bus",
                           value=options.bus)
    robot = options.description
    channel = options.channel
    if channel is None and options.bus != "serial":
        channel = robot.can_channel
    period = options.heartbeat_period
    transport = options.bus_kind.open(channel)
    driver = WheelDriver(transport, DriveConfig(
        node_ids=robot.node_ids, current_limit=robot.settings["current_limit"],
        heartbeat_period=period,
        startup_timeout=max(EXTERNAL_STARTUP_TIMEOUT, STARTUP_HEARTBEATS * period)))
    try:
        now = time.monotonic()
        driver.start(now)
        driver.await_ready(now, wall_clock())
    except BaseException:
        transport.close()
        raise
    return driver


def _hardware_stack(start: tuple[float, float], options: BaseOptions, log: Path | None,
                    tap: Callable[[can.Message], object] | None, scans: bool) -> Stack:
    """The real base: scanners first (in the description's order, unless `scans` is
    False), then the wheels; the bus recorded to `log` and `tap` once the wheels are up."""
    robot = options.description
    links = [s.link for s in robot.scanners]
    if scans and not options.lidar:
        raise SettingError(f"a real base needs its {len(links)} scanner"
                           f"{'s' if len(links) > 1 else ''} ({', '.join(links)}): bus "
                           f"{options.bus}" + (f" {options.channel}" if options.channel else "")
                           + " drives real wheels", setting="lidar")
    kinematics = options.kinematics
    poses = sensor_poses(robot) if scans else np.zeros((0, 4))
    with ExitStack() as resources:
        scanners = []
        for url in options.lidar if scans else ():
            scanners.append(Urg(url))
            resources.callback(scanners[-1].close)
        driver = open_wheels(options)
        resources.callback(driver.transport.close)
        surroundings = RealSurroundings(scanners, poses)
        base = HardwareBase(driver, kinematics, surroundings, (*start, 0.0),
                            headings=robot.scan_headings(),
                            localize=_scanless(options.localization, scans),
                            scan_period=robot.scan_time)
        resources.pop_all()
    return _external_stack(base, driver, log, tap)


def _external_stack(base: HardwareBase, driver: WheelDriver, log: Path | None,
                    tap: Callable[[can.Message], object] | None) -> Stack:
    """A Stack owning `base` (closing it stops the wheels and the bus), the bus recorded to
    `log` (stamped with Unix time, as candump does) and handed to `tap` (stamped with the
    base's clock) from now on."""
    stack_resources = ExitStack()
    stack_resources.callback(base.close)
    if log is not None:
        driver.transport.record(log)
    if tap is not None:
        driver.transport.tap(tap, clock=base.sim_time)
    return Stack(base, None, log, _resources=stack_resources)


def _hil_stack(world: World, start: tuple[float, float], options: BaseOptions,
               log: Path | None, tap: Callable[[can.Message], object] | None) -> Stack:
    """Hardware in the loop: the external wheels on options.bus/channel (started), the
    robot simulated in `world` at `start`; the bus recorded to `log` once the wheels are
    up."""
    with ExitStack() as resources:
        sim = Simulator(world, seed=options.seed, robot=options.description, start=start)
        resources.callback(sim.close)
        driver = open_wheels(options)
        resources.callback(driver.transport.close)
        lidar = SimLidar(sim)
        surroundings = SimulatedSurroundings(WheelFollower(sim), lidar)
        base = HardwareBase(driver, options.kinematics, surroundings, sim.pose(),
                            headings=options.description.scan_headings(),
                            localize=options.localization, scan_period=lidar.scan_time)
        resources.pop_all()
    return _external_stack(base, driver, log, tap)


def _sim_stack(world: World, start: tuple[float, float], options: BaseOptions,
               log: Path | None, tap: Callable[[can.Message], object] | None,
               scans: bool = True) -> Stack:
    resources = ExitStack()
    try:
        robot = options.description
        sim = Simulator(world, gui=options.gui, seed=options.seed, robot=robot, start=start,
                        mismatch=options.drawn)
        resources.callback(sim.close)
        lidar = SimLidar(sim)
        if options.mode == "kinematic":
            return Stack(KinematicBase(sim, lidar), sim, None, _resources=resources)
        nodes = robot.node_ids
        host, ports = _sim_bus(options.bus, options.channel, nodes, resources)
        emulated = emulate_wheels(sim, host, ports, options.faults, options.seed,
                                  bus_log=log, bus_tap=tap,
                                  heartbeat_period=options.heartbeat_period)
        wheels = BusWheels(_driver(emulated.host, robot, sim.geometry.max_speed,
                                   options.heartbeat_period), emulated.stepped)
        resources.callback(wheels.stop)
        _bring_up(wheels, sim)
        base = PhysicsBase(sim, lidar, wheels, kinematics=options.kinematics,
                           localize=_scanless(options.localization, scans))
        return Stack(base, sim, log, wheels, _resources=resources)
    except BaseException:
        resources.close()
        raise


def _sim_bus(bus: str, channel: str | None, nodes: Sequence[int],
             resources: ExitStack) -> tuple[Transport, list[Transport]]:
    """(host transport, one controller transport per node) of a simulated bus; all are
    closed by `resources`."""
    if bus_kind(bus).pty_pair:
        link = InProcessPty()
        resources.callback(link.close)
        host: Transport = SerialTransport(link.host)
        resources.callback(host.close)
        demux = MultidropDemux(SerialTransport(link.device))
        resources.callback(demux.close)
        return host, [demux.port(node) for node in nodes]
    virtual = bus_kind("virtual")
    name = channel or f"vrmap{next(_VIRTUAL_CHANNELS)}"
    host = resources.enter_context(virtual.open(name))
    controllers = LocalBus(uplink=virtual.open(name))
    resources.callback(controllers.close)
    return host, [controllers.endpoint() for _ in nodes]


def _driver(transport: Transport, robot: RobotDescription, max_speed: float,
            heartbeat_period: float) -> WheelDriver:
    """The host driver of `robot`'s wheels: wheel speed limit `max_speed` rad/s."""
    return WheelDriver(transport, DriveConfig(
        node_ids=robot.node_ids, vel_limit=max_speed / math.tau,
        current_limit=robot.settings["current_limit"], heartbeat_period=heartbeat_period,
        startup_timeout=STARTUP_HEARTBEATS * heartbeat_period))


@dataclass
class EmulatedWheels:
    """The simulated robot's side of its wheel bus (`emulate_wheels`): `host`, where the
    host's frames arrive (recorded, tapped and faulted as asked), the emulated
    `controllers`, and `stepped`, what must step every physics tick (the controllers, then
    the faults scheduled for them)."""

    host: Transport
    controllers: list[WheelController]
    stepped: list


def emulate_wheels(sim: Simulator, host: Transport, ports: Sequence[Transport],
                   faults: FaultSpec | None, seed: int, *, bus_log: Path | None = None,
                   bus_tap: Callable[[can.Message], object] | None = None,
                   **config: float) -> EmulatedWheels:
    """One emulated controller per wheel joint of `sim` (at the description's node ids),
    each on its port of `ports`, the host's link `host` recorded to `bus_log` and handed
    to `bus_tap` (stamped with the simulated clock, beneath the faults), then the link
    faults of `faults` applied to it (seeded with `seed`) and its controller faults
    scheduled. `config`: ControllerConfig fields (see `emulated_controllers`)."""
    def clock() -> float:
        return sim.time

    if bus_log is not None:
        host.record(bus_log, clock=clock)
    if bus_tap is not None:
        host.tap(bus_tap, clock=clock)
    if faults is not None and faults.on_bus:
        host = FaultyTransport(host, faults, seed, clock=clock)
    controllers = emulated_controllers(ports, sim, sim.description.node_ids,
                                       serial_seed=seed, **config)
    stepped: list = list(controllers)
    if faults is not None and faults.events():
        stepped.append(ControllerFaults(faults, controllers))
    return EmulatedWheels(host, controllers, stepped)


def emulated_controllers(ports: Sequence[Transport], sim: Simulator, nodes: Sequence[int],
                         serial_seed: int = 0, **config: float) -> list[WheelController]:
    """One emulated controller per wheel joint of `sim` at node ids `nodes`, each on its
    port; its torque limit the URDF's effort at the description's current limit, its
    heartbeat period and velocity-loop gains (vel_gain, vel_integrator_gain: what the
    robot's ODrives are tuned to) the description's unless `config` says otherwise, the
    rest of its configuration `config` (ControllerConfig fields); serial numbers seeded
    from the node id and `serial_seed`. A mismatch of `sim` with a cpr sets `encoder_cpr`."""
    settings = sim.description.settings
    cpr = sim.mismatch.cpr if sim.mismatch is not None else 0
    config = {name: settings[name] for name in
              ("current_limit", "heartbeat_period", "vel_gain", "vel_integrator_gain")} | (
        {"encoder_cpr": cpr} if cpr else {}) | config
    torque_constant = sim.geometry.max_torque / config["current_limit"]
    return [WheelController(port, JointMotor(sim, joint), node, config=ControllerConfig(
                torque_constant=torque_constant, **config), serial_seed=serial_seed)
            for port, joint, node in zip(ports, sim.wheel_joints, nodes, strict=True)]


def _bring_up(wheels: BusWheels, sim: Simulator) -> None:
    """Start the driver and tick it with the controllers and the physics, as a move does,
    until every wheel is in closed loop; up to STARTUP_ATTEMPTS tries. Raises DriveError
    naming the nodes that did not come up (or the bus)."""
    for _ in range(STARTUP_ATTEMPTS):
        wheels.start(sim.time)
        while wheels.driver.state is DriveState.STARTING:
            wheels.step(sim.time)
            sim.step()
        if wheels.driver.ready:
            return
    raise DriveError(wheels.fault() or f"wheel driver is {wheels.driver.state.value}")
