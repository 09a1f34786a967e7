"""Protocol 2.0 packets, against dynamixel-sdk's own PacketHandler(2.0) bytes (the reference)."""

import dynamixel_sdk as sdk
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexcpg.errors import ParameterError
from hexcpg.hardware import protocol2 as p2
from hexcpg.hardware.frames import BadFrame, Discarded, Instruction, Status


class CapturePort:
    """The part of a PortHandler the SDK's packet handler uses: what it writes is kept, and
    ``replies`` is what it reads (then a timeout)."""

    def __init__(self, replies: bytes = b""):
        self.is_using = False
        self.written = b""
        self.replies = bytearray(replies)
        self.baudrate = 1_000_000

    def clearPort(self):
        pass

    def writePort(self, packet):
        self.written += bytes(packet)
        return len(packet)

    def readPort(self, length):
        out, self.replies[:] = bytes(self.replies[:length]), self.replies[length:]
        return list(out)

    def setPacketTimeout(self, _n):
        pass

    def setPacketTimeoutMillis(self, _ms):
        pass

    def isPacketTimeout(self):
        return True


HANDLER = sdk.PacketHandler(2.0)


def sdk_bytes(call, *args) -> bytes:
    port = CapturePort()
    call(port, *args)
    return port.written


def sdk_stuffed(call, *args) -> bytes:
    """The SDK's packet, stuffed by its own addStuffing and its CRC by its own updateCRC.

    (dynamixel-sdk 4.1.0's txPacket drops addStuffing's result when a packet needs stuffing,
    so it sends such a packet unstuffed; its stuffing and CRC functions are the reference.)
    """
    packet = HANDLER.addStuffing(list(sdk_bytes(call, *args)))
    crc = HANDLER.updateCRC(0, packet, len(packet) - 2)
    return bytes(packet[:-2]) + crc.to_bytes(2, "little")


def test_the_e_manual_ping_example():
    # e-manual, Protocol 2.0, "Ping", example 1: ID 1 -> FF FF FD 00 01 03 00 01 19 4E
    assert p2.ping_packet(1) == bytes.fromhex("FFFFFD0001030001194E")


@pytest.mark.parametrize(
    ("ours", "theirs"),
    [
        (lambda: p2.ping_packet(7), lambda: sdk_bytes(HANDLER.ping, 7)),
        (lambda: p2.read_packet(3, 132, 4), lambda: sdk_bytes(HANDLER.read4ByteTxRx, 3, 132)),
        (lambda: p2.read_packet(3, 126, 10), lambda: sdk_bytes(HANDLER.readTxRx, 3, 126, 10)),
        (
            lambda: p2.write_packet(5, 116, (2048).to_bytes(4, "little")),
            lambda: sdk_bytes(HANDLER.write4ByteTxRx, 5, 116, 2048),
        ),
        (lambda: p2.write_packet(5, 64, b"\x01"), lambda: sdk_bytes(HANDLER.write1ByteTxOnly, 5, 64, 1)),
        # byte stuffing: the data holds FF FF FD, which the wire carries as FF FF FD FD
        (
            lambda: p2.write_packet(2, 116, b"\xff\xff\xfd\x00"),
            lambda: sdk_stuffed(HANDLER.write4ByteTxOnly, 2, 116, 0x00FDFFFF),
        ),
    ],
)
def test_instruction_bytes_equal_the_sdks(ours, theirs):
    assert ours() == theirs()


def test_stuffing_is_on_the_wire_and_in_length_and_crc():
    pkt = p2.write_packet(2, 116, b"\xff\xff\xfd\x00")
    assert b"\xff\xff\xfd\xfd" in pkt[7:] and pkt[5] == 1 + 2 + 4 + 1 + 2  # instruction, address, data, stuffed FD, CRC
    [ev] = p2.PacketParser(statuses=False).feed(pkt)
    assert ev == Instruction(2, p2.WRITE, b"\x74\x00\xff\xff\xfd\x00") and ev.size == len(pkt)


def test_sync_read_and_write_bytes_equal_the_sdks():
    port = CapturePort()
    group = sdk.GroupSyncRead(port, HANDLER, 126, 10)
    for sid in (1, 2, 18):
        group.addParam(sid)
    group.txPacket()
    assert port.written == p2.sync_read_packet(126, 10, [1, 2, 18])
    port = CapturePort()
    group = sdk.GroupSyncWrite(port, HANDLER, 116, 4)
    goals = {1: 2048, 4: 0x00FDFFFF, 9: 4095}
    for sid, v in goals.items():
        group.addParam(sid, list(v.to_bytes(4, "little")))
    group.txPacket()
    stuffed = HANDLER.addStuffing(list(port.written))  # goal 4's bytes need stuffing: see sdk_stuffed
    sdk_packet = bytes(stuffed[:-2]) + HANDLER.updateCRC(0, stuffed, len(stuffed) - 2).to_bytes(2, "little")
    assert sdk_packet == p2.sync_write_packet(116, 4, {s: v.to_bytes(4, "little") for s, v in goals.items()})


def test_the_sdk_reads_our_status_packets():
    # PING: model number 1060 (XL430-W250), firmware 46
    port = CapturePort(p2.status_packet(7, 0, (1060).to_bytes(2, "little") + b"\x2e"))
    model, result, error = HANDLER.ping(port, 7)
    assert (model, result, error) == (1060, sdk.COMM_SUCCESS, 0)
    # a 4-byte READ whose value needs stuffing, and an error byte
    port = CapturePort(p2.status_packet(3, p2.ALERT_BIT | 4, b"\xff\xff\xfd\x00"))
    value, result, error = HANDLER.read4ByteTxRx(port, 3, 132)
    assert (value, result, error) == (0x00FDFFFF, sdk.COMM_SUCCESS, 0x84)
    # a SYNC_READ's statuses, one after another
    statuses = b"".join(p2.status_packet(s, 0, (1000 + s).to_bytes(4, "little")) for s in (1, 2))
    port = CapturePort(statuses)
    group = sdk.GroupSyncRead(port, HANDLER, 132, 4)
    group.addParam(1), group.addParam(2)
    group.txPacket()
    assert group.rxPacket() == sdk.COMM_SUCCESS
    assert [group.getData(s, 132, 4) for s in (1, 2)] == [1001, 1002]


def test_parser_finds_frames_in_noise_and_flags_bad_crcs():
    good = p2.status_packet(4, 0, b"\x10\x20")
    bad = bytearray(p2.read_packet(4, 132, 4))
    bad[-1] ^= 0x01
    events = p2.PacketParser(statuses=False).feed(b"\x00\xff" + good + bytes(bad) + b"\xff\xff")
    assert events[0] == Discarded(b"\x00\xff")
    assert events[1] == Status(4, 0, b"\x10\x20")
    assert isinstance(events[2], BadFrame) and events[2].expected != events[2].received
    parser = p2.PacketParser(statuses=False)
    assert parser.feed(good[:5]) == [] and parser.pending == 5
    assert parser.flush() == [Discarded(good[:5])] and parser.pending == 0


def test_bad_arguments_are_refused():
    with pytest.raises(ParameterError, match="status_packet"):
        p2.instruction_packet(1, p2.STATUS)  # 0x55 marks a status, which carries an error byte
    with pytest.raises(ParameterError, match="servo_id"):
        p2.ping_packet(253)
    with pytest.raises(ParameterError, match="address"):
        p2.read_packet(1, 70000, 1)
    with pytest.raises(ParameterError, match="data\\[3\\]"):
        p2.sync_write_packet(116, 4, {3: b"\x00"})
    with pytest.raises(ParameterError, match="ids"):
        p2.sync_read_packet(116, 4, [])


packets = st.one_of(
    st.builds(p2.status_packet, st.integers(0, p2.MAX_ID), st.integers(0, 255), st.binary(max_size=40)),
    st.builds(
        p2.instruction_packet,
        st.integers(0, p2.MAX_ID),
        st.sampled_from(sorted(set(p2.INSTRUCTIONS) - {p2.STATUS})),
        st.binary(max_size=40),
    ),
)


def _encoded(event: Instruction | Status) -> bytes:
    if isinstance(event, Status):
        return p2.status_packet(event.servo_id, event.error, event.params)
    return p2.instruction_packet(event.servo_id, event.instruction, event.params)


@settings(max_examples=200, deadline=None)
@given(st.lists(packets, min_size=1, max_size=5), st.data())
def test_parser_round_trips_packets_fed_in_any_pieces(frames, data):
    stream = b"".join(frames)
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=6)))
    parser = p2.PacketParser(statuses=False)
    events = []
    for a, b in zip([0, *cuts], [*cuts, len(stream)]):
        events += parser.feed(stream[a:b])
    assert [_encoded(e) for e in events] == frames  # re-encoded: the same bytes came back
