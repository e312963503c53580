"""`--live [[HOST:]PORT]`: a run's topics (`vrmap.app.recording`) served as it drives, by
Foxglove's WebSocket server on the context the run records on, to a Foxglove that
connects (Open connection -> Foxglove WebSocket -> ws://127.0.0.1:8765).

The server sends what is logged while a client is subscribed, nothing from before (it
keeps no latest message per topic), and stops when the run ends.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import foxglove

from vrmap.errors import SettingError

HOST = "127.0.0.1"
"""Where the server listens unless told: loopback, this machine only."""
PORT = 8765
"""The port of `--live` given without one: Foxglove's default."""

Address = tuple[str, int]


def address(text: str) -> Address:
    """`--live`'s value, PORT or HOST:PORT (port 0: any free one), as (host, port)."""
    host, _, port = text.rpartition(":")
    if not (port.isdigit() and int(port) <= 65535):
        raise argparse.ArgumentTypeError(f"expected PORT or HOST:PORT, port 0-65535, got "
                                         f"{text!r}")
    return host or HOST, int(port)


@contextmanager
def live_view(where: Address | None) -> Iterator[foxglove.Context]:
    """A context to record on (`vrmap.app.recording.Recorder`), served at `where` (host,
    port) while the block runs, announced in one line on stderr with the port it got; not
    served if `where` is None. SettingError (setting "live") if it cannot listen there,
    e.g. the port is in use."""
    context = foxglove.Context()
    if where is None:
        yield context
        return
    host, port = where
    try:
        server = foxglove.start_server(name="vrmap", host=host, port=port, context=context)
    except RuntimeError as e:  # the SDK's "FoxgloveError: Failed to bind port: <os error>"
        why = re.sub(r" \(os error \d+\)$", "", str(e).rsplit(": ", 1)[-1])
        raise SettingError(f"cannot listen on {host}:{port}: {why}", setting="live",
                           value=f"{host}:{port}") from None
    print(f"live: ws://{host}:{server.port} (Foxglove: Open connection, Foxglove WebSocket)",
          file=sys.stderr, flush=True)
    try:
        yield context
    finally:
        server.stop()
