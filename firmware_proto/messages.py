"""The ODrive CAN Simple (firmware 0.6) messages this project uses, defined once.

`MESSAGES` is the single table: command id, name, direction, length and every field
(bit offset, width, type, unit). The DBC file shipped beside this module is generated
from it (`python -m firmware_proto.messages --write-dbc`) and all encoding and decoding
goes through that DBC via cantools, so the table, the DBC and the wire cannot disagree.

Ids are 11-bit standard CAN ids: ``node_id << 5 | cmd_id``. Byte order is little-endian,
floats are IEEE-754 float32. A `Get_*` message is requested with an RTR frame of the
same id; see `firmware_proto/README.md` for the full wire description.
"""

from __future__ import annotations

import argparse
import enum
import functools
from dataclasses import dataclass
from pathlib import Path

import cantools

DBC_PATH = Path(__file__).with_name("odrive_cansimple.dbc")
CMD_BITS = 5
CMD_MASK = (1 << CMD_BITS) - 1
MAX_NODE_ID = 0x3F
NODE_COUNT = MAX_NODE_ID + 1
"""The DBC covers every node id the protocol allows, 0..63."""


class AxisState(enum.IntEnum):
    """ODrive.Axis.AxisState of firmware 0.6."""

    UNDEFINED = 0
    IDLE = 1
    STARTUP_SEQUENCE = 2
    FULL_CALIBRATION_SEQUENCE = 3
    MOTOR_CALIBRATION = 4
    ENCODER_INDEX_SEARCH = 6
    ENCODER_OFFSET_CALIBRATION = 7
    CLOSED_LOOP_CONTROL = 8
    LOCKIN_SPIN = 9
    ENCODER_DIR_FIND = 10
    HOMING = 11
    ENCODER_HALL_POLARITY_CALIBRATION = 12
    ENCODER_HALL_PHASE_CALIBRATION = 13


class ControlMode(enum.IntEnum):
    """ODrive.Controller.ControlMode."""

    VOLTAGE_CONTROL = 0
    TORQUE_CONTROL = 1
    VELOCITY_CONTROL = 2
    POSITION_CONTROL = 3


class InputMode(enum.IntEnum):
    """ODrive.Controller.InputMode of firmware 0.6."""

    INACTIVE = 0
    PASSTHROUGH = 1
    VEL_RAMP = 2
    POS_FILTER = 3
    MIX_CHANNELS = 4
    TRAP_TRAJ = 5
    TORQUE_RAMP = 6
    MIRROR = 7
    TUNING = 8


class RebootAction(enum.IntEnum):
    """Reboot (0x16) `action` of firmware 0.6."""

    REBOOT = 0
    SAVE_CONFIGURATION = 1
    ERASE_CONFIGURATION = 2
    ENTER_DFU_MODE = 3


class ProcedureResult(enum.IntEnum):
    """ODrive.ProcedureResult (0.6), the values the emulated controller can report."""

    SUCCESS = 0
    BUSY = 1
    CANCELLED = 2
    DISARMED = 3
    NO_RESPONSE = 4
    INVALID_STATE = 13


class ODriveError(enum.IntFlag):
    """ODrive.Error bit flags of firmware 0.6 (Heartbeat axis_error, Get_Error fields).

    Firmware 0.5 used a different AxisError table (watchdog 0x800, estop 0x4000);
    0.6 moved to these values.
    """

    NONE = 0
    INITIALIZING = 0x1
    SYSTEM_LEVEL = 0x2
    TIMING_ERROR = 0x4
    MISSING_ESTIMATE = 0x8
    BAD_CONFIG = 0x10
    DRV_FAULT = 0x20
    MISSING_INPUT = 0x40
    DC_BUS_OVER_VOLTAGE = 0x100
    DC_BUS_UNDER_VOLTAGE = 0x200
    DC_BUS_OVER_CURRENT = 0x400
    DC_BUS_OVER_REGEN_CURRENT = 0x800
    CURRENT_LIMIT_VIOLATION = 0x1000
    MOTOR_OVER_TEMP = 0x2000
    INVERTER_OVER_TEMP = 0x4000
    VELOCITY_LIMIT_VIOLATION = 0x8000
    POSITION_LIMIT_VIOLATION = 0x10000
    WATCHDOG_TIMER_EXPIRED = 0x1000000
    ESTOP_REQUESTED = 0x2000000
    SPINOUT_DETECTED = 0x4000000
    BRAKE_RESISTOR_DISARMED = 0x8000000
    THERMISTOR_DISCONNECTED = 0x10000000
    CALIBRATION_ERROR = 0x40000000


def error_names(code: int) -> str:
    """`code` as 'NAME|NAME' (unknown bits in hex), or 'NONE'."""
    if code == 0:
        return "NONE"
    names = [f.name for f in ODriveError if f and code & f]
    unknown = code & ~sum(ODriveError)
    if unknown:
        names.append(f"0x{unknown:x}")
    return "|".join(names)


class Direction(enum.Enum):
    """Who sends a message."""

    TO_CTRL = "host->ctrl"
    TO_HOST = "ctrl->host"
    BOTH = "both"
    """Address: the host's request or assignment, the controller's answer."""


@dataclass(frozen=True)
class Field:
    """One signal: little-endian, `start` bit from byte 0 bit 0, `bits` wide.

    `kind` is 'u' (unsigned integer), 's' (signed integer) or 'f' (float32). `scale` is
    the value of one raw unit (Set_Input_Pos's int16 feed-forwards: 0.001). `choices`
    names integer values.
    """

    name: str
    start: int
    bits: int
    kind: str
    unit: str = ""
    choices: type[enum.IntEnum] | None = None
    scale: float = 1

    @property
    def byte_offset(self) -> int:
        return self.start // 8


@dataclass(frozen=True)
class MessageDef:
    """One CAN Simple command: `cmd_id` (5 bits), `name`, direction, `dlc` bytes, fields.

    `dlc` is the length in ODrive's DBC. `min_dlc` is the shortest payload a receiver
    accepts (the missing bytes read as zero): Set_Axis_State 4, Clear_Errors 0, Address 7
    (firmware 0.6.11's byte 7, Connection_ID, omitted); `encode` produces `dlc` bytes.
    `period` is the default cyclic period, s, for cyclic controller messages
    (None: off by default; see ControllerConfig). Controller-to-host messages can be
    requested by an RTR frame.
    """

    cmd_id: int
    name: str
    direction: Direction
    dlc: int
    fields: tuple[Field, ...]
    period: float | None = None
    comment: str = ""
    min_dlc: int | None = None

    @property
    def shortest(self) -> int:
        """The shortest payload accepted."""
        return self.dlc if self.min_dlc is None else self.min_dlc

def _f32(name: str, start: int, unit: str = "") -> Field:
    return Field(name, start, 32, "f", unit)


_MESSAGES = (
    MessageDef(0x00, "Get_Version", Direction.TO_HOST, 8, (
        Field("protocol_version", 0, 8, "u"),
        Field("hw_version_major", 8, 8, "u"),
        Field("hw_version_minor", 16, 8, "u"),
        Field("hw_version_variant", 24, 8, "u"),
        Field("fw_version_major", 32, 8, "u"),
        Field("fw_version_minor", 40, 8, "u"),
        Field("fw_version_revision", 48, 8, "u"),
        Field("fw_version_unreleased", 56, 8, "u"),
    ), comment="Protocol (always 2), hardware and firmware versions; answered on RTR."),
    MessageDef(0x01, "Heartbeat", Direction.TO_HOST, 8, (
        Field("axis_error", 0, 32, "u"),
        Field("axis_state", 32, 8, "u", choices=AxisState),
        Field("procedure_result", 40, 8, "u", choices=ProcedureResult),
        Field("trajectory_done", 48, 1, "u"),
    ), period=0.1, comment="Axis status; axis_error is active_errors | disarm_reason."),
    MessageDef(0x02, "Estop", Direction.TO_CTRL, 0, (),
               comment="Disarm now, latching ESTOP_REQUESTED."),
    MessageDef(0x03, "Get_Error", Direction.TO_HOST, 8, (
        Field("active_errors", 0, 32, "u"),
        Field("disarm_reason", 32, 32, "u"),
    ), comment="ODrive.Error flags; answered on RTR."),
    MessageDef(0x04, "RxSdo", Direction.TO_CTRL, 8, (
        Field("opcode", 0, 8, "u"),
        Field("endpoint_id", 8, 16, "u"),
        Field("reserved", 24, 8, "u"),
        Field("value", 32, 32, "u"),
    ), comment="Endpoint access (firmware_proto.endpoints): opcode 0 read, 1 write or call; "
               "the value bytes are the endpoint's type, little-endian, 4 bytes at most."),
    MessageDef(0x05, "TxSdo", Direction.TO_HOST, 8, (
        Field("reserved0", 0, 8, "u"),
        Field("endpoint_id", 8, 16, "u"),
        Field("reserved1", 24, 8, "u"),
        Field("value", 32, 32, "u"),
    ), comment="Answer to RxSdo: the value read, written, or a function's return value."),
    MessageDef(0x06, "Address", Direction.BOTH, 8, (
        Field("node_id", 0, 8, "u"),
        Field("serial_number", 8, 48, "u"),
    ), min_dlc=7, comment="Discovery: an RTR (to the node or 0x3F) is answered with node_id "
       "and serial_number; a data frame naming a serial (0: any) assigns node_id."),
    MessageDef(0x07, "Set_Axis_State", Direction.TO_CTRL, 8, (
        Field("requested_state", 0, 32, "u", choices=AxisState),
    ), min_dlc=4, comment="Accepted with 4 or 8 bytes (bytes 4-7 are ignored), sent with 8 as "
       "in ODrive's DBC."),
    MessageDef(0x09, "Get_Encoder_Estimates", Direction.TO_HOST, 8, (
        _f32("pos", 0, "rev"),
        _f32("vel", 32, "rev/s"),
    ), period=0.01, comment="Motor position and velocity estimate; cyclic, or on RTR."),
    MessageDef(0x0B, "Set_Controller_Mode", Direction.TO_CTRL, 8, (
        Field("control_mode", 0, 32, "u", choices=ControlMode),
        Field("input_mode", 32, 32, "u", choices=InputMode),
    )),
    MessageDef(0x0C, "Set_Input_Pos", Direction.TO_CTRL, 8, (
        _f32("input_pos", 0, "rev"),
        Field("vel_ff", 32, 16, "s", "rev/s", scale=0.001),
        Field("torque_ff", 48, 16, "s", "Nm", scale=0.001),
    ), comment="Position setpoint with int16 feed-forwards of 0.001 rev/s and 0.001 Nm."),
    MessageDef(0x0D, "Set_Input_Vel", Direction.TO_CTRL, 8, (
        _f32("vel", 0, "rev/s"),
        _f32("torque_ff", 32, "Nm"),
    ), comment="Velocity setpoint; feeds the watchdog."),
    MessageDef(0x0E, "Set_Input_Torque", Direction.TO_CTRL, 8, (
        _f32("input_torque", 0, "Nm"),
    )),
    MessageDef(0x0F, "Set_Limits", Direction.TO_CTRL, 8, (
        _f32("vel_limit", 0, "rev/s"),
        _f32("current_limit", 32, "A"),
    )),
    MessageDef(0x11, "Set_Traj_Vel_Limit", Direction.TO_CTRL, 8, (
        _f32("traj_vel_limit", 0, "rev/s"),
    )),
    MessageDef(0x12, "Set_Traj_Accel_Limits", Direction.TO_CTRL, 8, (
        _f32("traj_accel_limit", 0, "rev/s^2"),
        _f32("traj_decel_limit", 32, "rev/s^2"),
    )),
    MessageDef(0x13, "Set_Traj_Inertia", Direction.TO_CTRL, 8, (
        _f32("traj_inertia", 0, "Nm/(rev/s^2)"),
    )),
    MessageDef(0x14, "Get_Iq", Direction.TO_HOST, 8, (
        _f32("iq_setpoint", 0, "A"),
        _f32("iq_measured", 32, "A"),
    ), comment="Motor current (q axis); cyclic at iq_msg_rate_ms, or on RTR."),
    MessageDef(0x15, "Get_Temperature", Direction.TO_HOST, 8, (
        _f32("fet_temperature", 0, "deg C"),
        _f32("motor_temperature", 32, "deg C"),
    )),
    MessageDef(0x16, "Reboot", Direction.TO_CTRL, 1, (
        Field("action", 0, 8, "u", choices=RebootAction),
    ), comment="0 reboot, 1 save configuration, 2 erase configuration, 3 enter DFU mode."),
    MessageDef(0x17, "Get_Bus_Voltage_Current", Direction.TO_HOST, 8, (
        _f32("bus_voltage", 0, "V"),
        _f32("bus_current", 32, "A"),
    )),
    MessageDef(0x18, "Clear_Errors", Direction.TO_CTRL, 1, (
        Field("identify", 0, 8, "u"),
    ), min_dlc=0, comment="Clear active_errors and disarm_reason; identify=1 blinks the LED."),
    MessageDef(0x19, "Set_Absolute_Position", Direction.TO_CTRL, 8, (
        _f32("position", 0, "rev"),
    ), comment="Sets the position estimate."),
    MessageDef(0x1A, "Set_Pos_Gain", Direction.TO_CTRL, 8, (
        _f32("pos_gain", 0, "(rev/s) / rev"),
    )),
    MessageDef(0x1B, "Set_Vel_Gains", Direction.TO_CTRL, 8, (
        _f32("vel_gain", 0, "Nm / (rev/s)"),
        _f32("vel_integrator_gain", 32, "Nm / rev"),
    )),
    MessageDef(0x1C, "Get_Torques", Direction.TO_HOST, 8, (
        _f32("torque_target", 0, "Nm"),
        _f32("torque_estimate", 32, "Nm"),
    )),
    MessageDef(0x1D, "Get_Powers", Direction.TO_HOST, 8, (
        _f32("electrical_power", 0, "W"),
        _f32("mechanical_power", 32, "W"),
    )),
    MessageDef(0x1F, "Enter_DFU_Mode", Direction.TO_CTRL, 0, (),
               comment="Reboot into the DFU bootloader (the emulation refuses it)."),
)
MESSAGES: dict[str, MessageDef] = {m.name: m for m in _MESSAGES}
BY_CMD: dict[int, MessageDef] = {m.cmd_id: m for m in _MESSAGES}


def can_id(node_id: int, cmd_id: int) -> int:
    """The 11-bit arbitration id of command `cmd_id` for node `node_id`."""
    if not 0 <= node_id <= MAX_NODE_ID or not 0 <= cmd_id <= CMD_MASK:
        raise ValueError(f"node {node_id} / cmd {cmd_id:#x} out of range")
    return node_id << CMD_BITS | cmd_id


def split_id(arbitration_id: int) -> tuple[int, int]:
    """(node_id, cmd_id) of an 11-bit arbitration id."""
    return arbitration_id >> CMD_BITS, arbitration_id & CMD_MASK


def dbc_name(node_id: int, name: str) -> str:
    """The DBC message name, e.g. 'Axis1_Set_Input_Vel'."""
    return f"Axis{node_id}_{name}"


def dbc_text(node_count: int = NODE_COUNT) -> str:
    """The DBC file of `MESSAGES` for nodes 0..node_count-1, generated from the table."""
    nodes = [f"Axis{n}" for n in range(node_count)]
    lines = ['VERSION ""', "", "NS_ :", "    CM_", "    SIG_VALTYPE_", "    VAL_", "",
             "BS_:", "", "BU_: Host " + " ".join(nodes), ""]
    valtypes, vals, comments, senders = [], [], [], []
    for node in range(node_count):
        for m in _MESSAGES:
            fid = can_id(node, m.cmd_id)
            sender, receiver = ("Host", nodes[node])
            if m.direction is Direction.TO_HOST:
                sender, receiver = receiver, sender
            if m.direction is Direction.BOTH:
                senders.append(f"BO_TX_BU_ {fid} : Host,{nodes[node]};")
            lines.append(f"BO_ {fid} {dbc_name(node, m.name)}: {m.dlc} {sender}")
            for f in m.fields:
                sign = "-" if f.kind == "s" else "+"  # floats "+", as in ODrive's DBC
                lines.append(f' SG_ {f.name} : {f.start}|{f.bits}@1{sign} ({f.scale:g},0)'
                             f' [0|0] "{f.unit}" {receiver}')
                if f.kind == "f":
                    valtypes.append(f"SIG_VALTYPE_ {fid} {f.name} : 1;")
                if f.choices is not None:
                    pairs = " ".join(f'{c.value} "{c.name}"' for c in f.choices)
                    vals.append(f"VAL_ {fid} {f.name} {pairs} ;")
            lines.append("")
            if m.comment:
                comments.append(f'CM_ BO_ {fid} "{m.comment}";')
    return "\n".join(lines + senders + [""] + comments + [""] + valtypes + [""] + vals) + "\n"


@functools.cache
def database() -> cantools.database.can.Database:
    """The shipped DBC, loaded once."""
    return cantools.database.load_file(str(DBC_PATH), strict=True)


@functools.cache
def _dbc_message(cmd_id: int) -> cantools.database.can.Message:
    """The DBC layout of command `cmd_id`: node 0's message (every node's is the same; the
    64-node file takes a second to load, node 0's alone a few ms)."""
    return _node0_database().get_message_by_frame_id(cmd_id)


@functools.cache
def _node0_database() -> cantools.database.can.Database:
    return cantools.database.load_string(dbc_text(1), strict=True)


@functools.cache
def _encoder(name: str) -> tuple[int, cantools.database.can.Message | None, dict[str, float]]:
    """(cmd_id, DBC layout or None for an empty message, every field at 0) of `name`."""
    msg = MESSAGES[name]
    layout = _dbc_message(msg.cmd_id) if msg.fields else None
    return msg.cmd_id, layout, {f.name: 0 for f in msg.fields}


def encode(name: str, node_id: int, /, **values: float) -> tuple[int, bytes]:
    """(arbitration id, payload) of message `name` for `node_id` with the given field values.

    Missing fields default to 0. Values are physical (Set_Input_Pos's vel_ff 1.5 is sent
    as 1500). The payload is `dlc` bytes long. Raises KeyError/ValueError on
    an unknown message, node or field, or a value out of range (OverflowError).
    """
    cmd_id, layout, zeros = _encoder(name)
    fid = can_id(node_id, cmd_id)
    if not values.keys() <= zeros.keys():
        raise ValueError(f"{name}: unknown field(s) {sorted(values.keys() - zeros.keys())}")
    if layout is None:
        return fid, b""
    # every signal is given and the DBC sets no ranges, so cantools' strict checks add
    # nothing but time (half of an encode); a value that does not fit still raises
    return fid, bytes(layout.encode(zeros | values, scaling=True, strict=False))


def decode(arbitration_id: int, data: bytes) -> tuple[int, MessageDef, dict[str, float]]:
    """(node_id, message definition, field values) of a frame.

    A payload between the message's `shortest` and its `dlc` is read with the missing
    bytes as zero. Raises KeyError for an id not in the DBC and ValueError for a payload
    of another length; receivers drop such frames.
    """
    node_id, cmd_id = split_id(arbitration_id)
    msg = BY_CMD.get(cmd_id)
    if msg is None or node_id >= NODE_COUNT:
        raise KeyError(f"id {arbitration_id:#05x} is not a known message")
    if not msg.shortest <= len(data) <= msg.dlc:
        expected = (f"{msg.dlc}" if msg.shortest == msg.dlc
                    else f"{msg.shortest} to {msg.dlc}")
        raise ValueError(f"{msg.name}: {len(data)} bytes, expected {expected}")
    if not msg.fields:
        return node_id, msg, {}
    padded = bytes(data) + bytes(msg.dlc - len(data))
    values = _dbc_message(cmd_id).decode(padded, decode_choices=False, scaling=True)
    return node_id, msg, values


def main(argv: list[str] | None = None) -> int:
    """`--write-dbc` regenerates the shipped DBC; `--check-dbc` verifies it is current."""
    parser = argparse.ArgumentParser(prog="python -m firmware_proto.messages",
                                     description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write-dbc", action="store_true", help=f"write {DBC_PATH.name}")
    group.add_argument("--check-dbc", action="store_true", help="exit 1 if it is stale")
    args = parser.parse_args(argv)
    if args.write_dbc:
        DBC_PATH.write_text(dbc_text())
        print(f"wrote {DBC_PATH}")
        return 0
    current = DBC_PATH.exists() and DBC_PATH.read_text() == dbc_text()
    print(f"{DBC_PATH.name}: {'up to date' if current else 'stale'}")
    return 0 if current else 1


if __name__ == "__main__":
    raise SystemExit(main())
