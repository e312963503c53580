"""A serial link inside one process over a real pseudo-terminal pair (`os.openpty`).

`PtyLink().host` is a pyserial port on the pty's slave device (`/dev/pts/N`), opened just
as `SerialTransport` opens a USB adapter; `PtyLink().device` is the other end, the
master, with the few members of a pyserial port that `SerialTransport` uses. Put the
host driver on one and the (emulated) controllers on the other.

Linux hands pty bytes to the other side through a kernel work queue, so a frame just
written is usually not yet readable (measured here: 99.9 % of 15-byte writes). On a
single-threaded simulated clock that would make delivery depend on scheduling. Every
write on either end therefore waits, at most `timeout` s, until all its bytes are
readable at the other end: a frame sent in one tick is received in that tick, as on the
virtual CAN bus. Cost measured here: about 40 us per frame.
"""

from __future__ import annotations

import fcntl
import os
import select
import struct
import termios
import time
import tty
from collections.abc import Callable

import serial


def _readable(fd: int) -> int:
    """Bytes waiting to be read on terminal `fd` (FIONREAD)."""
    return struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0\0\0\0"))[0]


def _write_through(write: Callable[[bytes], int | None], data: bytes, peer: int,
                   timeout: float) -> int:
    """write(data), then wait until the `peer` end can read all of it; returns len(data).
    Raises OSError if the bytes do not arrive within `timeout` s (the peer's buffer is
    full because nobody reads it)."""
    target = _readable(peer) + len(data)
    write(data)
    deadline = time.monotonic() + timeout
    while _readable(peer) < target:
        if time.monotonic() > deadline:
            raise OSError(f"pty link: {len(data)} bytes not delivered within {timeout:g} s")
        select.select([], [], [], 0.0)
    return len(data)


class _HostPort(serial.Serial):
    """pyserial on the slave device whose writes wait for delivery to the master."""

    def __init__(self, path: str, peer: int, baudrate: int, delivery_timeout: float) -> None:
        super().__init__(path, baudrate=baudrate, timeout=0)
        self._peer = peer
        self._delivery_timeout = delivery_timeout

    def write(self, data: bytes) -> int:
        return _write_through(super().write, bytes(data), self._peer, self._delivery_timeout)


class _DevicePort:
    """The master end: what SerialTransport needs of a pyserial port (port, timeout,
    in_waiting, read, write, close)."""

    def __init__(self, fd: int, peer: int, name: str, delivery_timeout: float) -> None:
        self.fd = fd
        self.port = name
        self.timeout: float | None = 0
        """Read timeout, s: 0 never blocks, None waits (pyserial semantics)."""
        self._peer = peer
        self._delivery_timeout = delivery_timeout

    @property
    def in_waiting(self) -> int:
        return _readable(self.fd)

    def read(self, size: int = 1) -> bytes:
        """Up to `size` bytes; waits at most `timeout` s for the first."""
        if not select.select([self.fd], [], [], self.timeout)[0]:
            return b""
        return os.read(self.fd, size)

    def write(self, data: bytes) -> int:
        def write_all(chunk: bytes) -> None:
            while chunk:
                chunk = chunk[os.write(self.fd, chunk):]

        return _write_through(write_all, bytes(data), self._peer, self._delivery_timeout)

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


class PtyLink:
    """One pty pair: `host` (pyserial on `path`, the slave) and `device` (the master).

    The link keeps one more descriptor of the slave to see what is waiting there;
    `close` releases everything (idempotent)."""

    def __init__(self, baudrate: int = 1_000_000, timeout: float = 1.0) -> None:
        master, self._probe = os.openpty()
        tty.setraw(self._probe)  # no echo or line editing before pyserial configures it
        self.path = os.ttyname(self._probe)
        """The slave device, e.g. /dev/pts/3."""
        try:
            self.host = _HostPort(self.path, master, baudrate, timeout)
        except Exception:
            os.close(master)
            os.close(self._probe)
            raise
        self.device = _DevicePort(master, self._probe, f"{self.path}-master", timeout)

    def close(self) -> None:
        """Close both ends."""
        if self._probe < 0:
            return
        self.host.close()
        self.device.close()
        os.close(self._probe)
        self._probe = -1
