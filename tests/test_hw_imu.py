"""The IMU serial frame format, its parser, and the emulated IMU."""

import os
import pty
import tty

import numpy as np
import pytest

from hexcpg.hardware.imu import FrameParser, ImuError, SerialImuReader, format_frame
from hexcpg.sim.sensors import EmulatedImu


def test_frame_round_trip_and_checksum():
    frame = format_frame(1.234, np.radians([1.0, -2.5, 179.9]))
    assert frame.startswith(b"$IMU,1234,1.0,-2.5,179.9*") and frame.endswith(b"\r\n")
    (s,) = FrameParser().feed(frame)
    assert s.t_s == pytest.approx(1.234) and np.degrees(s.rpy) == pytest.approx([1.0, -2.5, 179.9])


def test_parser_resynchronises_and_rejects_bad_frames():
    good = format_frame(0.5, [0.1, 0.2, 0.3])
    bad = bytearray(format_frame(0.6, [0.1, 0.2, 0.3]))
    bad[8] ^= 0x01  # one flipped bit: the checksum no longer matches
    p = FrameParser()
    samples = p.feed(b"\x00\xffgarbage" + good[:7]) + p.feed(good[7:] + bytes(bad) + b"$IMU,nonsense*00\r\n" + good)
    assert len(samples) == 2 and p.bad_frames == 2
    assert all(s.t_s == pytest.approx(0.5) for s in samples)


def test_serial_reader_on_a_pseudo_terminal():
    master, slave = pty.openpty()
    tty.setraw(slave)
    reader = SerialImuReader(os.ttyname(slave))
    try:
        assert reader.latest() is None
        os.write(
            master, format_frame(0.01, np.radians([0.5, 0.0, 10.0])) + format_frame(0.02, np.radians([0.6, 0, 10]))
        )
        for _ in range(50):
            s = reader.latest()
            if s is not None and s.t_s == pytest.approx(0.02):
                break
        assert np.degrees(s.rpy[0]) == pytest.approx(0.6)
    finally:
        reader.close()
        os.close(master)
        os.close(slave)
    with pytest.raises(ImuError, match="cannot open"):
        SerialImuReader("/dev/does-not-exist")


def test_emulated_imu_follows_its_source_within_the_mysen_m_spec():
    t = [0.0]
    truth = np.radians([3.0, -4.0, 30.0])

    def source():
        t[0] += 0.01
        return t[0], truth

    imu = EmulatedImu(source, seed=1)
    readings = np.array([imu.latest().rpy for _ in range(500)])
    err = np.degrees(np.abs(readings - truth))
    assert np.mean(err[:, 0] <= 1.0) >= 0.99 and np.mean(err[:, 2] <= 2.0) >= 0.99
