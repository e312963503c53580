"""Serial (UART) framing of CAN Simple messages.

Each frame on the wire is ``COBS([id u16 LE][len u8][payload][crc u16 LE]) 0x00``:
`id` is the 11-bit CAN id (bit 15 set marks an RTR request; bits 11..14 are zero),
`len` the payload length (0..8), `crc` CRC-16/XMODEM (poly 0x1021, init 0, no
reflection, no final xor) over the id, len and payload bytes. COBS guarantees no 0x00
inside a frame, so the 0x00 delimiter resynchronises a receiver after any corruption.
"""

from __future__ import annotations

import struct

import crcmod.predefined
from cobs import cobs

MAX_PAYLOAD = 8
"""Payload bytes per frame (classic CAN)."""
RTR_FLAG = 0x8000
"""Bit of the id field that marks an RTR request."""
ID_MASK = 0x07FF
_HEADER = struct.Struct("<HB")
_CRC = struct.Struct("<H")
_MIN_RAW = _HEADER.size + _CRC.size
_MAX_RAW = _MIN_RAW + MAX_PAYLOAD
MAX_ENCODED = _MAX_RAW + _MAX_RAW // 254 + 1
"""Longest COBS-encoded frame body, bytes (without the delimiter)."""
DELIMITER = b"\x00"

crc16_xmodem = crcmod.predefined.mkCrcFun("xmodem")
"""CRC-16/XMODEM of a byte string (check value: b'123456789' -> 0x31C3)."""


def encode_frame(frame_id: int, payload: bytes = b"") -> bytes:
    """The wire bytes of one frame, delimiter included.

    `frame_id` is the CAN id, optionally or-ed with RTR_FLAG. Raises ValueError for an
    id with bits 11..14 set or a payload longer than MAX_PAYLOAD.
    """
    if frame_id & ~(ID_MASK | RTR_FLAG) or frame_id < 0:
        raise ValueError(f"frame id {frame_id:#x} is not an 11-bit CAN id (+ RTR flag)")
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    raw = _HEADER.pack(frame_id, len(payload)) + bytes(payload)
    return cobs.encode(raw + _CRC.pack(crc16_xmodem(raw))) + DELIMITER


class FrameDecoder:
    """Streaming decoder: feed it bytes as they arrive, get whole frames back.

    Survives split reads, garbage, dropped and corrupted bytes: a damaged frame is
    dropped and counted in `errors` (bad COBS, bad length, bad id, bad CRC, or no
    delimiter within MAX_ENCODED bytes); the next delimiter starts afresh. Never raises.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._overflow = False
        self.errors = 0
        """Frames dropped as damaged since construction."""
        self.frames = 0
        """Frames delivered since construction."""

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        """Consume `data`; return the (id field, payload) of every frame it completed."""
        out: list[tuple[int, bytes]] = []
        *complete, tail = bytes(data).split(DELIMITER)
        for part in complete:
            self._buf += part
            if self._overflow:
                self.errors += 1
            elif self._buf:
                frame = self._decode(bytes(self._buf))
                if frame is None:
                    self.errors += 1
                else:
                    self.frames += 1
                    out.append(frame)
            self._buf.clear()
            self._overflow = False
        if not self._overflow:
            self._buf += tail
            if len(self._buf) > MAX_ENCODED:
                self._buf.clear()
                self._overflow = True
        return out

    @staticmethod
    def _decode(body: bytes) -> tuple[int, bytes] | None:
        try:
            raw = cobs.decode(body)
        except cobs.DecodeError:
            return None
        if not _MIN_RAW <= len(raw) <= _MAX_RAW:
            return None
        frame_id, length = _HEADER.unpack_from(raw)
        if length != len(raw) - _MIN_RAW or frame_id & ~(ID_MASK | RTR_FLAG):
            return None
        (crc,) = _CRC.unpack_from(raw, len(raw) - _CRC.size)
        if crc != crc16_xmodem(raw[: -_CRC.size]):
            return None
        return frame_id, raw[_HEADER.size : _HEADER.size + length]
