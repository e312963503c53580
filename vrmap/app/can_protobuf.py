"""CAN Simple frames as protobuf messages Foxglove decodes itself, written straight from the
frame's bytes.

The schema is generated from the message table (`firmware_proto.messages.MESSAGES`): one
message `vrmap.can.<Name>` per command with the frame's `id`, `node`, `message`,
`direction` ("tx"/"rx", as the host's adapter saw it), `rtr`, `dlc`, `data` (payload, hex)
and `signals`, a `vrmap.can.<Name>Signals` with one field per signal in the table's units
(`vrmap.can.Frame` for an id outside the table: no signals). A float32 or a 32-bit signal
is carried as protobuf's own 4-byte little-endian form (float, fixed32), so its payload
bytes are copied, not decoded; the narrower integers become varints, the 48-bit serial
number a fixed64, a signed or scaled integer (Set_Input_Pos's feed-forwards) a double
of its physical value. A frame whose payload does not fit its message (a damaged frame) has no
`signals`. Decoded with the schema, a frame's signals equal `firmware_proto.messages.decode`.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Callable
from dataclasses import dataclass

from google.protobuf import descriptor_pb2

from firmware_proto.messages import BY_CMD, CMD_MASK, Field, MessageDef, split_id

PACKAGE = "vrmap.can"
_FRAME_FIELDS = (("id", "UINT32"), ("node", "UINT32"), ("message", "STRING"),
                 ("direction", "STRING"), ("rtr", "BOOL"), ("dlc", "UINT32"),
                 ("data", "STRING"))
_SIGNALS = len(_FRAME_FIELDS) + 1
"""The field number of `signals`, after the frame's own fields."""
_VARINT, _FIXED64, _LENGTH, _FIXED32 = 0, 1, 2, 5
_T = descriptor_pb2.FieldDescriptorProto


def _varint(n: int) -> bytes:
    out = bytearray()
    while n > 0x7F:
        out.append(n & 0x7F | 0x80)
        n >>= 7
    out.append(n)
    return bytes(out)


def _key(number: int, wire: int) -> bytes:
    return _varint(number << 3 | wire)


def _signal_type(f: Field) -> str:
    if f.kind == "f":
        return "FLOAT"
    if f.kind == "s" or f.scale != 1:
        return "DOUBLE"
    if f.bits == 32 and f.start % 8 == 0:
        return "FIXED32"
    return "FIXED64" if f.bits > 32 else "UINT32"


@functools.cache
def schema(name: str) -> bytes:
    """The FileDescriptorSet holding message `vrmap.can.<name>` (`Frame` for any id outside
    the table), serialized: a Foxglove protobuf schema's data."""
    file = descriptor_pb2.FileDescriptorProto(name="vrmap/can.proto", package=PACKAGE,
                                              syntax="proto3")
    frame = file.message_type.add(name=name)
    for number, (field, kind) in enumerate(_FRAME_FIELDS, start=1):
        frame.field.add(name=field, number=number, type=_T.Type.Value(f"TYPE_{kind}"),
                        label=_T.LABEL_OPTIONAL)
    msg = _by_name().get(name)
    if msg is not None and msg.fields:
        signals = file.message_type.add(name=f"{name}Signals")
        for number, f in enumerate(msg.fields, start=1):
            signals.field.add(name=f.name, number=number, label=_T.LABEL_OPTIONAL,
                              type=_T.Type.Value(f"TYPE_{_signal_type(f)}"))
        frame.field.add(name="signals", number=_SIGNALS, type=_T.TYPE_MESSAGE,
                        label=_T.LABEL_OPTIONAL, type_name=f".{PACKAGE}.{name}Signals")
    return descriptor_pb2.FileDescriptorSet(file=[file]).SerializeToString()


@functools.cache
def _by_name() -> dict[str, MessageDef]:
    return {m.name: m for m in BY_CMD.values()}


def _signal_encoder(number: int, f: Field) -> Callable[[bytes, int], bytes]:
    """bytes of signal `f` as field `number`, from (payload, payload as a little-endian int)."""
    kind = _signal_type(f)
    if kind in ("FLOAT", "FIXED32"):
        key, lo, hi = _key(number, _FIXED32), f.start // 8, f.start // 8 + 4
        return lambda data, _: key + data[lo:hi]
    mask, sign = (1 << f.bits) - 1, 1 << (f.bits - 1)

    def raw(whole: int) -> int:
        value = (whole >> f.start) & mask
        return value - (mask + 1) if f.kind == "s" and value & sign else value

    if kind == "DOUBLE":
        key = _key(number, _FIXED64)
        return lambda _, whole: key + struct.pack("<d", raw(whole) * f.scale + 0)
    if kind == "FIXED64":
        key = _key(number, _FIXED64)
        return lambda _, whole: key + raw(whole).to_bytes(8, "little")
    key = _key(number, _VARINT)
    return lambda _, whole: key + _varint(raw(whole))


@dataclass(frozen=True)
class _Layout:
    """How one command's frames are written."""

    name: str
    header: dict[tuple[bool, bool], bytes]
    """(rx, rtr) -> the encoded `message`, `direction` and `rtr` fields."""
    signals: tuple[Callable[[bytes, int], bytes], ...]
    shortest: int
    longest: int


@functools.cache
def _layout(cmd: int) -> _Layout:
    msg = BY_CMD.get(cmd)
    name = msg.name if msg is not None else f"cmd{cmd:02d}"
    text = name.encode()

    def header(rx: bool, rtr: bool) -> bytes:
        direction = b"rx" if rx else b"tx"
        return (_key(3, _LENGTH) + _varint(len(text)) + text + _key(4, _LENGTH) + b"\x02"
                + direction + (_key(5, _VARINT) + b"\x01" if rtr else b""))

    heads = {(rx, rtr): header(rx, rtr) for rx in (False, True) for rtr in (False, True)}
    if msg is None:
        return _Layout(name, heads, (), 1, 0)
    return _Layout(name, heads, tuple(_signal_encoder(n, f) for n, f in
                                      enumerate(msg.fields, start=1)), msg.shortest, msg.dlc)


@functools.cache
def _frame(arbitration_id: int) -> tuple[str, str, bytes]:
    """(topic, protobuf message name, the encoded `id` and `node` fields) of a frame id."""
    node, cmd = split_id(arbitration_id)
    name = _layout(cmd).name
    return (f"/can/node{node}/{name}", f"{PACKAGE}.{name if cmd in BY_CMD else 'Frame'}",
            _key(1, _VARINT) + _varint(arbitration_id) + _key(2, _VARINT) + _varint(node))


_DLC = tuple(_key(6, _VARINT) + _varint(n) for n in range(16))
_DATA = tuple(_key(7, _LENGTH) + _varint(2 * n) for n in range(16))
"""The encoded `dlc` field, and the `data` field's key and length, by payload length."""
_SIGNALS_KEY = _key(_SIGNALS, _LENGTH)


def encode_frame(arbitration_id: int, data: bytes, rtr: bool, dlc: int,
                 rx: bool) -> tuple[str, str, bytes]:
    """(topic `/can/node<N>/<message>`, protobuf message name, encoded message) of a frame."""
    topic, name, head = _frame(arbitration_id)
    layout = _layout(arbitration_id & CMD_MASK)
    out = [head, layout.header[rx, rtr], _DLC[dlc]]
    if data:
        out += [_DATA[len(data)], data.hex().encode()]
    if not rtr and layout.signals and layout.shortest <= len(data) <= layout.longest:
        payload = data + bytes(layout.longest - len(data))
        whole = int.from_bytes(payload, "little")
        signals = b"".join([encode(payload, whole) for encode in layout.signals])
        out += [_SIGNALS_KEY, _varint(len(signals)), signals]
    return topic, name, b"".join(out)
