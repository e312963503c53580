"""Frame transports: one small interface over python-can buses and serial ports.

`Transport` carries (id, payload, rtr) frames and nothing else; the protocol lives in
`messages`. `CanTransport` wraps any python-can bus, `SerialTransport` any pyserial URL
using `serial_framing`; `firmware_proto.buses` opens the one a bus name asks for. Either
can record every frame it sends or receives in candump log format (`record("bus.log")`,
python-can's Logger) and hand each to other listeners (`tap`).
"""

from __future__ import annotations

import select
import time
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import can
import serial
from can.interfaces.slcan import slcanBus

from firmware_proto.errors import BusError
from firmware_proto.serial_framing import ID_MASK, RTR_FLAG, FrameDecoder, encode_frame


class TransportError(BusError):
    """A transport could not be opened: `setting` "bus" or "channel", `value` what was given."""


@dataclass(frozen=True)
class Frame:
    """One received frame: 11-bit `arbitration_id`, `data`, RTR flag, receive time (s)."""

    arbitration_id: int
    data: bytes
    is_remote: bool = False
    timestamp: float = 0.0


class Transport(ABC):
    """Sends and receives standard-id CAN frames; never blocks longer than asked."""

    channel_name = ""
    _taps: tuple[tuple[Callable[[can.Message], object], Callable[[], float]], ...] = ()

    @abstractmethod
    def _send(self, arbitration_id: int, data: bytes, rtr: bool, dlc: int) -> None: ...

    @abstractmethod
    def _recv(self, timeout: float) -> Frame | None: ...

    @abstractmethod
    def _close(self) -> None: ...

    def send(self, arbitration_id: int, data: bytes = b"", rtr: bool = False,
             dlc: int | None = None) -> None:
        """Send one frame. For an RTR frame `data` must be empty and `dlc` (default 0)
        is the requested length. Raises ValueError on an invalid frame."""
        data = bytes(data)
        if rtr and data:
            raise ValueError("an RTR frame carries no data")
        dlc = (0 if rtr else len(data)) if dlc is None else dlc
        self._send(arbitration_id, data, rtr, dlc)
        self._record(arbitration_id, data, rtr, dlc, is_rx=False)

    def recv(self, timeout: float | None = 0.0) -> Frame | None:
        """The next received frame, or None after `timeout` s (0: poll, None: wait)."""
        frame = self._recv(timeout)
        if frame is not None:
            self._record(frame.arbitration_id, frame.data, frame.is_remote,
                         len(frame.data), is_rx=True)
        return frame

    def record(self, path: str | Path, clock: Callable[[], float] = time.time) -> None:
        """Append every frame sent or received from now on to `path` (candump for .log),
        stamped with `clock()` s (the simulated clock in the simulator)."""
        self.tap(can.Logger(str(path)), clock)

    def tap(self, listener: Callable[[can.Message], object],
            clock: Callable[[], float] = time.time) -> None:
        """Hand every frame sent or received from now on to `listener` as a can.Message
        stamped with `clock()` s (`is_rx` tells the direction). A listener with `stop()`
        (a python-can Listener) is stopped when the transport closes."""
        self._taps = (*self._taps, (listener, clock))

    def close(self) -> None:
        """Release the bus or port and flush the recordings."""
        self._close()
        taps, self._taps = self._taps, ()
        for listener, _ in taps:
            if hasattr(listener, "stop"):
                listener.stop()

    def _record(self, arbitration_id: int, data: bytes, rtr: bool, dlc: int,
                is_rx: bool) -> None:
        """Hand the frame to every tap: one Message per clock, shared by the taps on it
        (they only read it)."""
        stamped: dict[Callable[[], float], can.Message] = {}
        for listener, clock in self._taps:
            msg = stamped.get(clock)
            if msg is None:
                msg = stamped[clock] = can.Message(
                    arbitration_id=arbitration_id, data=data, is_remote_frame=rtr, dlc=dlc,
                    is_extended_id=False, timestamp=clock(), channel=self.channel_name,
                    is_rx=is_rx)
            listener(msg)

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class CanTransport(Transport):
    """Frames over any python-can bus (virtual, socketcan, slcan, pcan, ...).

    A poll (`recv(0.0)`) of an SLCAN adapter reads for as long as its port has bytes
    waiting. python-can's slcan bus returns None for each of the adapter's replies (the
    `z` CR that acknowledges every frame sent, as a CANable does), so a poll that stopped
    there would leave the frames behind it for the next poll: with three setpoints per
    control tick, feedback fell hundreds of ms behind whenever the polling thread slowed.
    Asking the kernel first also makes an empty poll cheap (4 us instead of 125 us here)."""

    def __init__(self, bus: can.BusABC) -> None:
        self.bus = bus
        name = getattr(bus, "channel_id", None) or getattr(bus, "channel", None)
        self.channel_name = "".join(name.split()) if isinstance(name, str) else "can"
        self._fd = bus.fileno() if isinstance(bus, slcanBus) else None

    def _send(self, arbitration_id: int, data: bytes, rtr: bool, dlc: int) -> None:
        msg = can.Message(arbitration_id=arbitration_id, data=data, is_remote_frame=rtr,
                          dlc=dlc, is_extended_id=False, check=True)
        self.bus.send(msg)

    def _recv(self, timeout: float | None) -> Frame | None:
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            polling = remaining == 0.0 and self._fd is not None
            if polling and not select.select([self._fd], [], [], 0.0)[0]:
                return None
            msg = self.bus.recv(remaining)
            if msg is None:
                if polling:
                    continue  # an adapter's reply line: more may wait behind it
                return None
            if not (msg.is_error_frame or msg.is_extended_id):
                return Frame(msg.arbitration_id, bytes(msg.data), msg.is_remote_frame,
                             msg.timestamp)

    def _close(self) -> None:
        self.bus.shutdown()


class SerialTransport(Transport):
    """Frames over a serial port (`serial_framing`): any pyserial URL or device path.

    Examples: '/dev/ttyUSB0', a pty slave path, 'loop://'. `errors` counts damaged
    frames dropped by the decoder. An RTR frame is sent with RTR_FLAG and no payload
    (the requested length is implied by the message id).
    """

    def __init__(self, port: str | serial.SerialBase, baudrate: int = 1_000_000) -> None:
        if isinstance(port, str):
            port = serial.serial_for_url(port, baudrate=baudrate, timeout=0)
        self.port = port
        self.channel_name = str(port.port or "serial")
        self._decoder = FrameDecoder()
        self._pending: deque[Frame] = deque()

    @property
    def errors(self) -> int:
        """Damaged frames dropped since the port was opened."""
        return self._decoder.errors

    def _send(self, arbitration_id: int, data: bytes, rtr: bool, dlc: int) -> None:
        if arbitration_id & ~ID_MASK:
            raise ValueError(f"id {arbitration_id:#x} is not an 11-bit CAN id")
        self.port.write(encode_frame(arbitration_id | (RTR_FLAG if rtr else 0), data))

    def _recv(self, timeout: float | None) -> Frame | None:
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._pending:
            remaining = None if deadline is None else max(0.0, deadline - time.monotonic())
            waiting = self.port.in_waiting
            if waiting:
                chunk = self.port.read(waiting)
            elif remaining == 0.0:
                return None
            else:
                self.port.timeout = remaining
                chunk = self.port.read(1)
                self.port.timeout = 0
                if not chunk:
                    return None
            now = time.time()
            for frame_id, payload in self._decoder.feed(chunk):
                self._pending.append(Frame(frame_id & ID_MASK, payload,
                                           bool(frame_id & RTR_FLAG), now))
        return self._pending.popleft()

    def _close(self) -> None:
        self.port.close()


class LocalBus:
    """An in-process CAN bus for one thread: a frame sent on one endpoint is received by
    every other endpoint, in order. python-can's virtual bus does the same across threads,
    but deep-copies each frame for each receiver under a lock, which made up half the
    CPU of `vrmap serve`'s loop; `Frame`s are immutable, so here they are shared.

    With an `uplink` (a transport on another bus: python-can's virtual bus the host is on)
    the endpoints sit behind it as CAN nodes behind one connection: what an endpoint sends
    also goes out on the uplink at once, and whatever the uplink receives reaches every
    endpoint when one of them next finds its own queue empty. Several emulated controllers
    then cost the virtual bus one copy per frame instead of one per controller. The bus
    owns its uplink (`close`)."""

    def __init__(self, uplink: Transport | None = None) -> None:
        self.uplink = uplink
        self._queues: list[deque[Frame]] = []

    def endpoint(self) -> LocalEndpoint:
        """A new transport on this bus."""
        queue: deque[Frame] = deque()
        self._queues.append(queue)
        return LocalEndpoint(self, queue)

    def close(self) -> None:
        """Close the uplink, if any."""
        if self.uplink is not None:
            self.uplink.close()

    def _deliver(self, frame: Frame, sender: deque[Frame] | None) -> None:
        for queue in self._queues:
            if queue is not sender:
                queue.append(frame)

    def _pull(self) -> None:
        """Hand every frame waiting on the uplink to every endpoint."""
        while (frame := self.uplink.recv(0.0)) is not None:
            self._deliver(frame, None)


class LocalEndpoint(Transport):
    """One endpoint of a LocalBus; `recv` never waits (nothing else runs meanwhile)."""

    channel_name = "local"

    def __init__(self, bus: LocalBus, queue: deque[Frame]) -> None:
        self.bus = bus
        self._queue = queue

    def _send(self, arbitration_id: int, data: bytes, rtr: bool, dlc: int) -> None:
        self.bus._deliver(Frame(arbitration_id, data, rtr, time.monotonic()), self._queue)
        if self.bus.uplink is not None:
            self.bus.uplink.send(arbitration_id, data, rtr, dlc)

    def _recv(self, timeout: float | None) -> Frame | None:
        if not self._queue and self.bus.uplink is not None:
            self.bus._pull()
        return self._queue.popleft() if self._queue else None

    def _close(self) -> None:
        self._queue.clear()
