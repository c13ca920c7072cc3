"""``agriq base-bridge``: set-points from LCM (memq://, in-process) to the firmware's serial
line, checked on a pseudo-terminal (the bridge opens the slave end with pyserial, the test
reads the master end, as the firmware would read its port)."""

import math
import os
import select
import signal
import subprocess
import sys
import time

import lcm
import pytest

import agriq_drake.base_bridge as mut
from agriq_drake import cli
from agriq_drake.lcmtypes import AGRIQ_BASE_SETPOINT, lcmt_agriq_base_setpoint


def setpoint(utime=1_000_000, pitch_ref=0.1234, roll_ref=0.0, advance_ref=1.5):
    message = lcmt_agriq_base_setpoint()
    message.utime = utime
    message.pitch_ref, message.roll_ref, message.advance_ref = pitch_ref, roll_ref, advance_ref
    return message


# s: how long a line may take to reach the pty's master end before the test gives up (a hang
# guard: the pty hands a write over through the kernel's work queue, which a busy machine delays).
LINE_GUARD = 60.0


def read_line(fd):
    """The next line written to the pty's other end, with its b"\\n" (read a byte at a time, so
    what follows it stays unread). Nothing written is seen as the next line being another one:
    see ``assert_next_line``."""
    data = b""
    deadline = time.monotonic() + LINE_GUARD
    while not data.endswith(b"\n"):
        remaining = deadline - time.monotonic()
        assert remaining > 0, f"no whole line on the pty within {LINE_GUARD} s (read {data!r})"
        if select.select([fd], [], [], remaining)[0]:
            chunk = os.read(fd, 1)
            assert chunk, f"the pty closed after {data!r}"
            data += chunk
    return data


def assert_next_line(publish, firmware, utime):
    """Publish a valid set-point newer than any so far: the next line on the pty is its line, so
    nothing was written since the last line read (the bridge writes in the order it receives)."""
    publish(setpoint(utime=utime, pitch_ref=0.25, advance_ref=0.5))
    assert read_line(firmware) == b"<0.2500,0.0000,0.5000>\n"


@pytest.fixture
def limits():
    return mut.SetpointLimits.from_parameters()


@pytest.fixture
def pty():
    master, slave = os.openpty()
    yield master, os.ttyname(slave)
    os.close(master)
    os.close(slave)


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


@pytest.fixture
def rig(pty, limits):
    """(bridge, publish, firmware_end, log lines, clock): a bridge on memq:// and a pty."""
    master, slave_path = pty
    port = mut.open_serial(slave_path)
    bus = lcm.LCM("memq://")
    logs, clock = [], FakeClock()
    dut = mut.BaseBridge(port, limits=limits, lcm=bus, log=logs.append, clock=clock)

    def publish(message_or_bytes):
        data = message_or_bytes if isinstance(message_or_bytes, bytes) else message_or_bytes.encode()
        bus.publish(AGRIQ_BASE_SETPOINT, data)
        assert dut.spin_once(1.0), "the bridge did not receive the datagram"

    yield dut, publish, master, logs, clock
    dut.close()
    port.close()


# --- the line --------------------------------------------------------------------------------
def test_format_setpoint_gives_the_firmware_line(limits):
    assert mut.format_setpoint(0.1234, 0.0, 1.5, limits=limits) == b"<0.1234,0.0000,1.5000>\n"
    assert mut.format_setpoint(-0.05, -0.0, 0.0, limits=limits) == b"<-0.0500,0.0000,0.0000>\n"  # no "-0.0000"
    assert mut.format_setpoint(0.123449, 0.01, 2, limits=limits) == b"<0.1234,0.0100,2.0000>\n"
    # The limits themselves are accepted and never rounded past: upper 33 deg = 0.575958... rad.
    line = mut.format_setpoint(limits.pitch_upper, limits.roll_limit, 5.0, limits=limits)
    assert line == b"<0.5759,0.0174,5.0000>\n"
    assert mut.format_setpoint(limits.pitch_lower, -limits.roll_limit, 0.0, limits=limits).startswith(b"<-0.0949,")


def test_the_widest_line_fits_the_firmware_buffer():
    wide = mut.SetpointLimits(pitch_lower=-1.5, pitch_upper=1.5, roll_limit=math.radians(20.0),
                              advance_max=mut.ADVANCE_MAX_FIRMWARE, allow_negative_advance=True)
    line = mut.format_setpoint(-1.5, -wide.roll_limit, -99.99, limits=wide)
    assert line == b"<-1.5000,-0.3490,-99.9900>\n"
    assert len(line) - 3 <= mut.FIRMWARE_FIELD_CHARS  # the markers and "\n" are not stored


def test_format_setpoint_refuses_and_names_the_field_the_range_and_the_value(limits):
    cases = [
        ((0.7, 0.0, 1.0), r"pitch_ref: expected a finite angle within \[-0\.0949, 0\.5760\] rad \(\[-5\.44, 33\.00\] "
                          r"deg, models/agriq_parameters.yaml pitch\), received 0\.7"),
        ((-0.1, 0.0, 1.0), r"pitch_ref: .* received -0\.1$"),
        ((math.nan, 0.0, 1.0), r"pitch_ref: expected a finite angle .* received nan"),
        ((0.1, math.radians(2.0), 1.0), r"roll_ref: expected a finite angle within \+-0\.0175 rad \(\+-1 deg, "
                                        r"the bridge's roll limit\), received 0\.0349"),
        ((0.1, 0.0, math.inf), r"advance_ref: expected a finite advance within \[0, 5\] m .*received inf"),
        ((0.1, 0.0, 5.01), r"advance_ref: expected a finite advance within \[0, 5\] m \(the firmware drives "
                           r"forward only\), received 5\.01"),
        ((0.1, 0.0, -0.5), r"advance_ref: .*forward only\), received -0\.5"),
        ((0.1, "0", 1.0), r"roll_ref: expected a finite angle .* received '0'"),
        ((True, 0.0, 1.0), r"pitch_ref: .* received True"),
    ]
    for (pitch, roll, advance), match in cases:
        with pytest.raises(ValueError, match=match):
            mut.format_setpoint(pitch, roll, advance, limits=limits)


def test_negative_advance_only_when_allowed(limits):
    import dataclasses

    both_ways = dataclasses.replace(limits, allow_negative_advance=True)
    assert mut.format_setpoint(0.1, 0.0, -0.5, limits=both_ways) == b"<0.1000,0.0000,-0.5000>\n"
    with pytest.raises(ValueError, match=r"advance_ref: expected a finite advance within \[-5, 5\] m, received -6"):
        mut.format_setpoint(0.1, 0.0, -6.0, limits=both_ways)


def test_limits_are_checked(limits):
    with pytest.raises(ValueError, match=r"roll_limit: expected within \[0, 0\.3491\] rad .*received"):
        mut.SetpointLimits.from_parameters(roll_limit=math.radians(30.0))
    with pytest.raises(ValueError, match=r"advance_max: expected within \(0, 99\.99\] m .*received 0\.0"):
        mut.SetpointLimits.from_parameters(advance_max=0.0)
    with pytest.raises(ValueError, match=r"advance_max: .*received 150"):
        mut.SetpointLimits.from_parameters(advance_max=150)
    with pytest.raises(ValueError, match=r"pitch: expected -pi/2 < pitch_lower < pitch_upper"):
        mut.SetpointLimits(pitch_lower=0.5, pitch_upper=0.1)
    assert (limits.pitch_lower, limits.pitch_upper) == pytest.approx((math.radians(-5.44), math.radians(33.0)))


# --- the bridge on a pty ---------------------------------------------------------------------
def test_a_valid_setpoint_arrives_as_the_exact_line(rig):
    dut, publish, firmware, logs, _ = rig
    publish(setpoint(utime=1_000_000, pitch_ref=0.1234, advance_ref=1.5))
    assert read_line(firmware) == b"<0.1234,0.0000,1.5000>\n"
    publish(setpoint(utime=2_000_000, pitch_ref=0.3, advance_ref=0.25))
    assert read_line(firmware) == b"<0.3000,0.0000,0.2500>\n"
    stats = dut.statistics
    assert (stats.received, stats.forwarded, stats.refused, stats.duplicates) == (2, 2, 0, 0)
    assert stats.last_line == b"<0.3000,0.0000,0.2500>\n" and stats.last_utime == 2_000_000
    assert logs[0].startswith("forwarded utime 1000000: <0.1234,0.0000,1.5000>")


def test_bad_setpoints_are_refused_with_named_reasons_and_nothing_is_written(rig):
    dut, publish, firmware, logs, clock = rig
    publish(setpoint(utime=5_000_000))
    assert read_line(firmware) == b"<0.1234,0.0000,1.5000>\n"
    good = setpoint(utime=6_000_000).encode()
    refused = [
        (setpoint(utime=6_000_000, pitch_ref=math.radians(40.0)), "pitch_ref", "received 0.698"),
        (setpoint(utime=6_000_000, pitch_ref=math.nan), "pitch_ref", "received nan"),
        (setpoint(utime=6_000_000, advance_ref=-1.0), "advance_ref", "received -1.0"),
        (b"\x00garbage, not LCM\xff", "fingerprint", "received 0x0067617262616765"),
        (good[:30], "roll_ref", "6 bytes (truncated datagram)"),
        (good + b"\x00", "datagram", "trailing bytes"),
        (setpoint(utime=4_000_000), "utime", "received 4000000"),   # older than the forwarded one
        (setpoint(utime=5_000_000, pitch_ref=0.2), "utime", "expected > 5000000"),  # same utime, other content
    ]
    for k, (datagram, field, text) in enumerate(refused, start=1):
        clock.now += 10.0  # every refusal is reported
        publish(datagram)
        stats = dut.statistics
        assert stats.forwarded == 1, f"refused datagram {k} was forwarded"
        assert stats.refused == k
        assert stats.last_refusal.startswith(f"{field}: expected ") and text in stats.last_refusal, stats.last_refusal
        assert logs[-1] == f"refused: {stats.last_refusal}"
    stats = dut.statistics
    assert stats.forwarded == 1 and stats.last_utime == 5_000_000
    assert stats.refused_by_field == {"pitch_ref": 2, "advance_ref": 1, "fingerprint": 1, "roll_ref": 1,
                                      "datagram": 1, "utime": 2}
    # Still working: the next newer valid set-point goes out, and it is the next line on the port
    # (no refused datagram was written before it).
    publish(good)
    assert read_line(firmware) == b"<0.1234,0.0000,1.5000>\n"
    assert "10 received, 2 forwarded, 8 refused" in dut.statistics.summary()


def test_a_duplicate_is_ignored_not_refused(rig):
    dut, publish, firmware, _, _ = rig
    datagram = setpoint(utime=7_000).encode()
    publish(datagram)
    assert read_line(firmware) == b"<0.1234,0.0000,1.5000>\n"
    publish(datagram)
    stats = dut.statistics
    assert (stats.forwarded, stats.duplicates, stats.refused) == (1, 1, 0)
    assert_next_line(publish, firmware, utime=8_000)  # once only: the firmware would advance another 1.5 m


def test_refusals_are_logged_at_a_bounded_rate_and_all_counted(rig):
    dut, publish, firmware, logs, clock = rig
    for _ in range(5):
        publish(b"junk")
    assert dut.statistics.refused == 5
    assert len(logs) == 1 and logs[0].startswith("refused: fingerprint: expected 8 bytes")
    clock.now += mut.REFUSAL_LOG_INTERVAL
    publish(setpoint(pitch_ref=1.0))
    assert len(logs) == 2 and logs[1].startswith("refused: pitch_ref:")
    assert logs[1].endswith("(and 4 more refused since the last report)")
    assert dut.statistics.forwarded == 0
    assert_next_line(publish, firmware, utime=2_000_000)


class BrokenPort:
    def write(self, data):
        raise OSError(5, "Input/output error")

    def flush(self):
        pass


def test_a_failing_serial_port_is_reported_not_raised(limits):
    logs = []
    dut = mut.BaseBridge(BrokenPort(), limits=limits, lcm=lcm.LCM("memq://"), log=logs.append)
    outcome = dut.handle_datagram(setpoint().encode())
    assert outcome.action == "write_failed" and "Input/output error" in outcome.reason
    assert dut.failed and dut.statistics.forwarded == 0 and dut.statistics.write_failures == 1
    assert "serial write failed for b'<0.1234,0.0000,1.5000>\\n'" in logs[0]
    # An LCM handler that is handed anything at all does not raise.
    dut._on_datagram(AGRIQ_BASE_SETPOINT, None)
    assert dut.statistics.last_refusal == "datagram: expected bytes, received NoneType"
    dut.close()


# --- the command -------------------------------------------------------------------------------
def test_the_command_explains_bad_arguments(capsys, pty):
    _, slave_path = pty
    with pytest.raises(SystemExit) as exit_:
        cli.main(["base-bridge"])
    assert exit_.value.code == 2 and "the following arguments are required: --serial" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["base-bridge", "--serial", slave_path, "--baud", "0"])
    assert "--baud: expected a whole number of baud > 0, received '0'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main(["base-bridge", "--serial", slave_path, "--advance_max", "nan"])
    assert "--advance_max: expected a finite number, received 'nan'" in capsys.readouterr().err

    assert cli.main(["base-bridge", "--serial", "/nonexistent/ttyACM9", "--lcm_url", "memq://"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("agriq base-bridge: --serial /nonexistent/ttyACM9: cannot open it at 115200 baud: ")
    assert "No such file or directory" in err
    assert cli.main(["base-bridge", "--serial", slave_path, "--lcm_url", "bogus://nowhere"]) == 2
    assert "--lcm_url bogus://nowhere: cannot open it" in capsys.readouterr().err
    assert cli.main(["base-bridge", "--serial", slave_path, "--lcm_url", "memq://", "--roll_limit_deg", "25"]) == 2
    assert "--roll_limit_deg: roll_limit: expected within [0, 0.3491] rad" in capsys.readouterr().err
    assert cli.main(["base-bridge", "--serial", slave_path, "--lcm_url", "memq://", "--advance_max", "-1"]) == 2
    assert "--advance_max: advance_max: expected within (0, 99.99] m" in capsys.readouterr().err


def test_the_real_command_opens_the_pty_runs_and_stops_on_sigint(pty):
    _, slave_path = pty
    process = subprocess.Popen(
        [sys.executable, "-m", "agriq_drake.cli", "base-bridge", "--serial", slave_path, "--lcm_url", "memq://"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # The banner is printed once the SIGINT handler is in place (base_bridge_command.run).
        deadline = time.monotonic() + LINE_GUARD
        banner = ""
        while not banner and time.monotonic() < deadline and process.poll() is None:
            if select.select([process.stdout], [], [], 0.5)[0]:
                banner = process.stdout.readline()
        if not banner.startswith(f"agriq base-bridge: forwarding AGRIQ_BASE_SETPOINT on memq:// to {slave_path} at "
                                 "115200 baud; limits: pitch [-5.44, 33.00] deg"):
            process.kill()
            _, err = process.communicate(timeout=LINE_GUARD)
            pytest.fail(f"agriq base-bridge printed no banner within {LINE_GUARD} s (exit {process.returncode}): "
                        f"{banner!r}\n{err}")
        process.send_signal(signal.SIGINT)
        try:
            out, err = process.communicate(timeout=LINE_GUARD)
        except subprocess.TimeoutExpired:
            pytest.fail(f"agriq base-bridge did not exit within {LINE_GUARD} s of SIGINT")
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, err
    assert "agriq base-bridge: stopped: 0 received, 0 forwarded, 0 refused, 0 duplicates ignored" in out
    assert "Traceback" not in err
