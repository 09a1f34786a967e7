"""The two encodings behind one Codec (hexcpg.hardware.codec): the same builders, parser and
events of one shape on Protocol 1.0 and 2.0, each test run over both."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexcpg.errors import ParameterError
from hexcpg.hardware import protocol1 as p1
from hexcpg.hardware import protocol2 as p2
from hexcpg.hardware.codec import CODECS, PROTOCOL_1, PROTOCOL_2, codec_for, codec_of
from hexcpg.hardware.frames import BadFrame, Discarded, Instruction, Status
from hexcpg.robot import load_robot
from hexcpg.shipped_robots import resolve_robot

BOTH = pytest.mark.parametrize("codec", [PROTOCOL_1, PROTOCOL_2], ids=repr)
ADDRESS_BYTES = {1.0: 1, 2.0: 2}  # a READ or WRITE's address: 1 byte on Protocol 1.0, 2 on 2.0


def _consumed(events) -> int:
    """Bytes the events account for."""
    return sum(
        len(e.data) if isinstance(e, Discarded) else len(e.raw) if isinstance(e, BadFrame) else e.size for e in events
    )


@BOTH
@settings(max_examples=300, deadline=None)
@given(noise=st.binary(max_size=300), data=st.data())
def test_the_parser_accounts_for_every_byte_and_finds_the_next_packet(codec, noise, data):
    servo_id = data.draw(st.integers(0, codec.max_id))
    params = data.draw(st.binary(min_size=1, max_size=20))
    parser = codec.parser(statuses=False)
    events = parser.feed(noise)
    assert _consumed(events) + parser.pending == len(noise)  # held back or accounted for
    events += parser.flush()
    assert _consumed(events) == len(noise) and parser.pending == 0
    events = parser.feed(codec.write_packet(servo_id, 30, params))
    address = (30).to_bytes(ADDRESS_BYTES[codec.version], "little")
    assert events == [Instruction(servo_id, p1.WRITE, address + params)] and parser.pending == 0


@BOTH
def test_a_status_and_an_instruction_come_back_as_one_shape_of_event(codec):
    status = codec.status_packet(7, 4, b"\x10\x20")
    ping = codec.ping_packet(3)
    events = codec.parser(statuses=True).feed(b"\x00" + status)
    assert events == [Discarded(b"\x00"), Status(7, 4, b"\x10\x20")] and events[1].size == len(status)
    assert codec.parser(statuses=False).feed(ping) == [Instruction(3, p1.PING, b"")]
    assert codec.status_length(2) == len(status)
    exact = codec.exact_status(status, 7, 2)
    assert exact is None or exact == events[1]  # the fast path, where the codec has one, agrees


@BOTH
def test_a_bad_frame_is_reported_and_the_parser_recovers(codec):
    bad = bytearray(codec.read_packet(3, 36, 2))
    bad[-1] ^= 0x01
    events = codec.parser(statuses=False).feed(bytes(bad) + codec.ping_packet(3))
    assert isinstance(events[0], BadFrame) and events[0].raw == bytes(bad) and events[0].expected != bad[-1]
    assert (events[0].servo_id, events[0].code) == (3, p1.READ)
    assert events[1] == Instruction(3, p1.PING, b"")
    text = codec.bad_frame_text(events[0])
    assert f"{events[0].received:#x}"[2:] in text and "expected" in text


def test_the_codecs_differ_where_the_protocols_do():
    assert (PROTOCOL_1.version, PROTOCOL_2.version) == (1.0, 2.0) and set(CODECS) == {1.0, 2.0}
    assert codec_of(1) is PROTOCOL_1 and codec_of(2.0) is PROTOCOL_2
    with pytest.raises(ParameterError, match="1.0, 2.0"):
        codec_of(3.0)
    assert PROTOCOL_1.sync_read_packet is None and PROTOCOL_2.sync_read_packet is p2.sync_read_packet
    assert PROTOCOL_1.exact_status(p1.status_packet(1, 0), 1, 0) == Status(1, 0, b"")
    assert PROTOCOL_2.exact_status(p2.status_packet(1, 0), 1, 0) is None  # CRC and stuffing: the parser
    assert PROTOCOL_1.ping_model(Status(1, 0, b"")) is None  # Protocol 1.0 READs the model number
    assert PROTOCOL_2.ping_model(Status(1, 0, b"\x24\x04\x2e")) == 1060
    assert 1_000_000 in PROTOCOL_1.bauds and 4_000_000 in PROTOCOL_2.bauds and 57600 in PROTOCOL_2.bauds
    # the same goals, each protocol's SYNC_WRITE: 2-byte words in one pass (1.0), 4 bytes (2.0)
    ids, ticks = [1, 2], [512, 700]
    assert PROTOCOL_1.sync_write_values(30, 2, ids, ticks) == p1.sync_write_packet(
        30, 2, {1: (512).to_bytes(2, "little"), 2: (700).to_bytes(2, "little")}
    )
    assert PROTOCOL_2.sync_write_values(116, 4, ids, ticks) == p2.sync_write_packet(
        116, 4, {1: (512).to_bytes(4, "little"), 2: (700).to_bytes(4, "little")}
    )


def test_the_error_byte_means_what_its_protocol_says():
    from hexcpg.hardware.bus_errors import OverheatingError, OverloadError, ServoError

    assert isinstance(PROTOCOL_1.servo_error(5, 0x04), OverheatingError)  # bit 2, overheating
    assert not PROTOCOL_1.alert(0xFF) and PROTOCOL_2.alert(p2.ALERT_BIT) and not PROTOCOL_2.alert(4)
    err = PROTOCOL_2.servo_error(5, 4)
    assert type(err) is ServoError and "data range error" in str(err)
    assert isinstance(PROTOCOL_2.servo_error(5, p2.ALERT_BIT, 1 << 5), OverloadError)
    assert isinstance(PROTOCOL_2.servo_error(5, p2.ALERT_BIT, 1 << 2), OverheatingError)
    assert "hardware alert" in str(PROTOCOL_2.servo_error(5, p2.ALERT_BIT, 0))


@pytest.mark.parametrize("name, version", [("phantomx-ax12a", 1.0), ("xl430-hexapod", 2.0)])
def test_a_robot_gets_the_codec_its_servo_models_speak(name, version):
    assert codec_for(resolve_robot(name)).version == version
    assert codec_for(load_robot()) is PROTOCOL_1


@pytest.mark.parametrize("module", [p1, p2], ids=["protocol1", "protocol2"])
def test_a_parser_is_always_told_which_side_it_reads(module):
    # on Protocol 1.0 a host-side parser left to a default would read statuses as instructions
    for call in (lambda: module.PacketParser(), lambda: module.PacketParser(True)):
        with pytest.raises(TypeError, match="statuses|positional"):
            call()
    assert module.PacketParser(statuses=True).feed(module.status_packet(3, 0, b"\x01")) == [Status(3, 0, b"\x01")]
