"""LocalBus behind an uplink: emulated nodes on one connection to python-can's virtual bus."""

import uuid

import can

from firmware_proto.transport import CanTransport, LocalBus


def _virtual(channel: str) -> CanTransport:
    return CanTransport(can.Bus(interface="virtual", channel=channel))


def test_nodes_behind_an_uplink_see_the_host_and_each_other_and_the_host_sees_them():
    channel = f"t{uuid.uuid4().hex}"
    host = _virtual(channel)
    bus = LocalBus(uplink=_virtual(channel))
    a, b = bus.endpoint(), bus.endpoint()
    try:
        host.send(0x2D, b"\x01" * 8)
        assert a.recv(0.0).data == b"\x01" * 8 and b.recv(0.0).data == b"\x01" * 8
        a.send(0x49, b"\x02" * 8)
        assert b.recv(0.0).arbitration_id == 0x49  # a sibling's frame, as on CAN
        assert a.recv(0.0) is None  # never its own
        got = host.recv(1.0)
        assert (got.arbitration_id, got.data) == (0x49, b"\x02" * 8)
        b.send(0x3F << 5 | 0x06, rtr=True, dlc=8)
        got = host.recv(1.0)
        assert got.is_remote and got.arbitration_id == 0x7E6
        assert host.recv(0.0) is None
    finally:
        bus.close()
        host.close()


def test_the_virtual_bus_holds_one_receiver_for_all_nodes_behind_the_uplink():
    channel = f"t{uuid.uuid4().hex}"
    host = _virtual(channel)
    bus = LocalBus(uplink=_virtual(channel))
    nodes = [bus.endpoint() for _ in range(3)]
    try:
        assert len(host.bus.channel) == 2  # python-can copies each frame once per receiver
        host.send(0x0D, bytes(8))
        assert all(n.recv(0.0) is not None for n in nodes)
    finally:
        bus.close()
        host.close()
