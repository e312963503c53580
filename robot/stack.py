"""Assemble everything the navigator drives, and take it down again.

`open_stack(world, mode=..., bus=...)` returns a `Stack`: the simulator, both scanners and
a `vrmap.base.Base`:

- `mode="kinematic"`: `KinematicBase`, which places the robot at each target. No bus.
- `mode="physics"`: `PhysicsBase` whose wheels are `BusWheels`: WheelDriver -> transport
  -> one emulated `WheelController` per wheel (its motor the wheel's PyBullet joint) ->
  joints -> contact -> the base moves. All of it runs on the simulated clock in one
  thread, one physics tick servicing driver, bus and controllers, so the same world and
  seed give the same run.

Simulated buses: `virtual` (python-can's in-process bus; a channel name of its own per
stack unless `channel` is given, so stacks can coexist) and `serial` without a channel
(a real pty pair, `firmware_proto.ptylink`: the driver on the slave device through
pyserial, the three controllers on the master behind `firmware_proto.hub.SerialHub`,
which hands each frame to its node like a multi-drop line would). Any other bus
(`socketcan`, `serial` with a port, another python-can interface) reaches real wheel
controllers, which cannot turn simulated wheels: `open_stack` refuses it, and
`open_hardware_driver` opens it for a real base.

`bus_log` records every frame on the bus, as the host's adapter saw it (beneath any
injected faults), in candump format. `fault` is a `firmware_proto.faults` spec applied
to the driver's side of the bus (both directions) on the simulated clock.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np

from firmware_proto.controller import ControllerConfig, WheelController
from firmware_proto.faults import (
    ControllerFaults,
    FaultSpec,
    FaultSpecError,
    FaultyTransport,
    parse_fault_spec,
)
from firmware_proto.hub import SerialHub
from firmware_proto.ptylink import PtyLink
from firmware_proto.transport import (
    BUS_CHOICES,
    FORBIDDEN_INTERFACES,
    SerialTransport,
    Transport,
    TransportError,
    open_transport,
)
from robot.bases import JointMotor, KinematicBase, PhysicsBase
from robot.drive import (
    BusWheels,
    DriveConfig,
    DriveError,
    DriveState,
    WheelDriver,
    wall_clock,
)
from robot.kinematics import URDF_PATH
from robot.lidar import Lidar
from robot.sim import Simulator
from robot.world import World, load_world
from vrmap.base import Base

MODES = ("physics", "kinematic")
SIM_BUSES = ("virtual", "serial")
"""Buses the simulator can drive (serial only without --channel: a pty pair)."""
STARTUP_ATTEMPTS = 8
"""Driver start-ups tried before giving up: on a lossy bus one lost Set_Axis_State or
a few lost heartbeats fail an attempt."""
STARTUP_TIMEOUT = 0.3
"""s per start-up attempt: three heartbeat periods."""
CURRENT_LIMIT = 10.0
"""A sent to every controller; with the torque constant below it gives the URDF's effort."""
_VIRTUAL_CHANNELS = itertools.count()
"""Virtual buses are in-process: a counter keeps coexisting stacks apart, deterministically."""


class StackError(ValueError):
    """An option combination cannot be built; one line naming the option (--bus, ...)."""


@dataclass
class Stack:
    """What open_stack built. A context manager; `close` is idempotent and stops the
    wheels before releasing bus, ports, recording and simulator."""

    base: Base
    sim: Simulator | None
    bus_log: Path | None
    wheels: BusWheels | None = None
    """Physics mode: the driver and the emulated controllers; else None."""
    _resources: ExitStack = field(default_factory=ExitStack, repr=False)

    def reset(self, x: float, y: float, yaw: float = 0.0, seed=None) -> None:
        """Between trials: place the robot at (x, y, yaw) (map frame, m, rad; simulator
        only), zero the wheels and keep the bus up (restart the driver if it faulted).
        `seed` (anything numpy's default_rng takes) restarts the sensor noise, so a trial
        scans the same whatever ran before it. Raises DriveError if the wheels do not
        come back."""
        if seed is not None and self.sim is not None:
            self.sim.rng = np.random.default_rng(seed)
        if self.wheels is not None:
            self.wheels.command(np.zeros(len(self.wheels.driver.config.node_ids)))
        if self.sim is not None:
            self.sim.set_pose(x, y, yaw)
        if isinstance(self.base, PhysicsBase):
            self.base.yaw = yaw
        if self.wheels is not None and not self.wheels.driver.ready:
            _bring_up(self.wheels, self.sim)

    def close(self) -> None:
        """Stop the wheels, then close everything (flushing the bus log)."""
        self._resources.close()

    def __enter__(self) -> Stack:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_stack(world: World | str, *, mode: str = "physics", bus: str = "virtual",
               channel: str | None = None, seed: int = 0, fault: str | None = None,
               gui: bool = False, bus_log: Path | str | None = None,
               start: tuple[float, float] | None = None,
               urdf: Path | str = URDF_PATH) -> Stack:
    """Build the simulated robot in `world` (a World or a load_world spec) at `start`
    (default world.start, yaw 0), the robot model `urdf`. In physics mode the wheels are
    up (closed loop) on return. Raises StackError for a bad option, DriveError if the
    wheels do not start."""
    if mode not in MODES:
        raise StackError(f"--mode: unknown mode {mode!r} ({' or '.join(MODES)})")
    _check_sim_bus(bus, channel)
    spec = _fault_spec(fault)
    if mode == "kinematic" and spec is not None:
        raise StackError("--fault: kinematic mode has no bus to fault (use --mode physics)")
    world = load_world(world) if isinstance(world, str) else world
    resources = ExitStack()
    try:
        sim = Simulator(world, gui=gui, seed=seed, urdf=urdf, start=start)
        resources.callback(sim.close)
        lidar = Lidar(sim)
        if mode == "kinematic":
            return Stack(KinematicBase(sim, lidar), sim, None, _resources=resources)
        nodes = tuple(range(len(sim.wheel_joints)))
        host, ports = _sim_bus(bus, channel, nodes, resources)
        log = Path(bus_log) if bus_log is not None else None
        if log is not None:
            host.record(log, clock=lambda: sim.time)
        if spec is not None and spec.on_bus:
            host = FaultyTransport(host, spec, seed, clock=lambda: sim.time)
        controllers = _controllers(ports, sim, nodes)
        emulated: list = list(controllers)
        if spec is not None and spec.events():
            try:
                emulated.append(ControllerFaults(spec, controllers))
            except FaultSpecError as exc:
                raise StackError(str(exc)) from None
        wheels = BusWheels(_driver(host, nodes, sim.geometry.max_speed), emulated)
        resources.callback(wheels.stop)
        _bring_up(wheels, sim)
        base = PhysicsBase(sim, lidar, wheels)
        return Stack(base, sim, log, wheels, _resources=resources)
    except BaseException:
        resources.close()
        raise


def open_hardware_driver(bus: str, channel: str | None,
                         node_ids: Sequence[int] = (0, 1, 2)) -> WheelDriver:
    """A WheelDriver for real wheel controllers on `bus`/`channel`, started (closed loop
    confirmed by heartbeats) on the wall clock; the caller ticks it with time.monotonic()
    and closes `driver.transport`. Raises StackError if the bus cannot be opened,
    DriveError (transport closed) if the controllers do not come up."""
    _check_bus_name(bus)
    if bus == "serial" and not channel:
        raise StackError("--channel: --bus serial needs a device or pyserial URL")
    try:
        transport = open_transport(bus, channel)
    except TransportError as exc:
        where = f"--bus {bus}" + (f" --channel {channel}" if channel else "")
        reason = str(exc).removeprefix(f"{where}: ")
        shown = repr(channel) if channel else f"the default {bus} channel"
        raise StackError(f"--channel: cannot open {shown}: {reason}") from None
    driver = WheelDriver(transport, DriveConfig(node_ids=tuple(node_ids)))
    try:
        now = time.monotonic()
        driver.start(now)
        driver.await_ready(now, wall_clock())
    except BaseException:
        transport.close()
        raise
    return driver


def _check_bus_name(bus: str) -> None:
    if bus in FORBIDDEN_INTERFACES:
        raise StackError(f"--bus: {bus} refused: {FORBIDDEN_INTERFACES[bus]}")
    if bus != "serial" and bus not in can.interfaces.VALID_INTERFACES:
        raise StackError(f"--bus: unknown bus {bus!r} ({BUS_CHOICES})")


def reaches_hardware(bus: str, channel: str | None) -> bool:
    """True if `bus`/`channel` reaches real wheel controllers (not a simulated bus).
    Raises StackError for an unknown or refused bus name."""
    _check_bus_name(bus)
    return bus not in SIM_BUSES or (bus == "serial" and bool(channel))


def _check_sim_bus(bus: str, channel: str | None) -> None:
    """Refuse buses that reach real controllers: they cannot turn simulated wheels."""
    if not reaches_hardware(bus, channel):
        return
    if bus not in SIM_BUSES:
        raise StackError(f"--bus: {bus} reaches real wheel controllers, which cannot turn "
                         "simulated wheels; the simulator needs --bus virtual or serial "
                         "(a real base: --bus socketcan --channel can0 --lidar FRONT,BACK)")
    raise StackError(f"--channel: {channel!r} is a real serial port; the simulator "
                     "needs --bus serial without --channel (a pty pair)")


def _fault_spec(fault: str | None) -> FaultSpec | None:
    """The parsed spec, None for no faults."""
    if fault is None:
        return None
    try:
        spec = parse_fault_spec(fault)
    except FaultSpecError as exc:
        raise StackError(str(exc)) from None
    return None if spec == FaultSpec() else spec


def _sim_bus(bus: str, channel: str | None, nodes: Sequence[int],
             resources: ExitStack) -> tuple[Transport, list[Transport]]:
    """(host transport, one controller transport per node) of a simulated bus; all are
    closed by `resources`."""
    if bus == "serial":
        link = PtyLink()
        resources.callback(link.close)
        host: Transport = SerialTransport(link.host)
        resources.callback(host.close)
        hub = SerialHub(SerialTransport(link.device))
        resources.callback(hub.close)
        return host, [hub.port(node) for node in nodes]
    name = channel or f"vrmap{next(_VIRTUAL_CHANNELS)}"
    host = resources.enter_context(open_transport("virtual", name))
    return host, [resources.enter_context(open_transport("virtual", name)) for _ in nodes]


def _driver(transport: Transport, nodes: tuple[int, ...], max_speed: float) -> WheelDriver:
    """The host driver: wheel speed limit `max_speed` rad/s (the URDF's)."""
    return WheelDriver(transport, DriveConfig(node_ids=nodes, vel_limit=max_speed / math.tau,
                                              current_limit=CURRENT_LIMIT,
                                              startup_timeout=STARTUP_TIMEOUT))


def _controllers(ports: Sequence[Transport], sim: Simulator,
                 nodes: Sequence[int]) -> list[WheelController]:
    """One emulated controller per wheel joint, its torque limit the URDF's effort."""
    config = ControllerConfig(torque_constant=sim.geometry.max_torque / CURRENT_LIMIT)
    return [WheelController(port, JointMotor(sim, joint), node, config=config)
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
