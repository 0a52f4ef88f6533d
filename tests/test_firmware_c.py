"""The C reference firmware (firmware/): the same bytes as the emulated firmware, paper-reference
flown through it with the Python plant behind it, its MAVLink parser fuzzed under ASan/UBSan,
the embedded port compile-checked, and autopilot-sitl --hil's arguments.

The contract itself (watchdog, arming, clamping, bad frames) is tests/test_contract.py, which
runs against both firmwares.
"""

from __future__ import annotations

import asyncio
import dataclasses
import math
import random
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.config import load_vehicle
from autopilot.flight import scenario_mission
from autopilot.gcs.mission_files import format_wpl
from autopilot.sim import SimRun, fly_sim
from firmware_bridge.link import FirmwareLink, LinkHealth, MavlinkFramer, TopsideLink
from firmware_bridge.messages import FirmwareHeartbeat, ImuSample, ThrusterCommand, TopsideHeartbeat
from sitl.firmware import FirmwareEmulator
from sitl.hil import REPLY, REQUEST, HilPlant
from sitl.scenarios import get_scenario
from sitl.simulator import Simulator
from tests.c_firmware import FIRMWARE_DIR, build, host_firmware, run_make
from tests.test_contract import PLANT, PWM, N, Topside, fly, heartbeat, servo

FUZZ_FRAMES = 100_000


# --------------------------------------------------------------------------- the same bytes


def noisy_controller(k: int, imu: ImuSample) -> list[bytes]:
    """Armed from sample 10; commands that depend on the sensor noise (so on the seed)."""
    u = int(np.clip(1500 + 400 * (imu.accel_m_s2[2] + 9.80665), 1100, 1900))
    hb = heartbeat(k >= 10) if k in (0, 10) or k % 20 == 0 else b""
    return [hb + servo(imu.time_boot_ms, 1500, 1500, u, u, u, 1500)]


async def test_c_firmware_puts_the_same_bytes_on_the_wire_as_the_emulated_one() -> None:
    flights = {k: await fly(k, Topside(noisy_controller, stop_after=120)) for k in ("emulated", "c")}
    emu, c = flights["emulated"], flights["c"]
    assert len(c.top.imus) == 120 and len(c.top.received) > 120 * 61
    n = min(len(emu.top.received), len(c.top.received))  # the last sample races the stop
    assert n > 119 * 61 and emu.top.received[:n] == c.top.received[:n]
    assert emu.top.sent == c.top.sent  # so the topside answered the same
    periods = min(len(emu.sim.periods), len(c.sim.periods))
    assert [p for _, p in emu.sim.periods[:periods]] == [p for _, p in c.sim.periods[:periods]]
    assert emu.sim.events_start_s == c.sim.events_start_s == pytest.approx(0.5)


async def test_same_bytes_with_a_position_sensor() -> None:
    """LOCAL_POSITION_NED (2 Hz) inside the sample, between pressure and IMU, on both."""
    sensors = dataclasses.replace(
        PLANT.sensors, position=dataclasses.replace(PLANT.sensors.position, enabled=True)
    )
    plant = dataclasses.replace(PLANT, sensors=sensors)
    flights = {
        k: await fly(k, Topside(noisy_controller, stop_after=45), plant=plant) for k in ("emulated", "c")
    }
    emu, c = flights["emulated"].top, flights["c"].top
    n = min(len(emu.received), len(c.received))
    assert n > 44 * 61 and emu.received[:n] == c.received[:n]
    kinds = [m.get_type() for m in mavlink.MAVLink(None).parse_buffer(bytes(c.received)) or []]
    sample = ["SCALED_PRESSURE"] * 2 + ["LOCAL_POSITION_NED"] * 2 + ["SCALED_IMU"] * 2  # each frame twice
    assert kinds[:8] == ["HEARTBEAT", "SYS_STATUS", *sample]
    assert kinds.count("LOCAL_POSITION_NED") == 2 * 5  # samples 0, 10, 20, 30, 40


def test_hil_plant_reads_the_sensors_like_the_emulated_firmware() -> None:
    """Sans-IO: the plant answers sample k with the emulator's readings of sample k, advances
    one period per step, repeats its answer to a repeated request, and stops at the duration."""
    emu = FirmwareEmulator(Simulator(PLANT, seed=3), rate_hz=20.0, pwm=PWM, watchdog_s=0.5)
    plant = HilPlant(Simulator(PLANT, seed=3), rate_hz=20.0, pwm=PWM, duration_s=0.5)
    link = TopsideLink()
    pwm = [1500, 1500, 1700, 1700, 1700, 1500]
    for k in range(10):
        req = REQUEST.pack(b"RFWP", 1, k, 1, N, 0, *pwm, *[0] * (16 - N))
        reply = plant.handle(req)
        assert reply is not None and plant.handle(req) == reply  # idempotent
        _, kk, t_ms, flags, _press, _temp, *rest = REPLY.unpack(reply)
        imu = next(m for m in link.receive(emu.sample(), 0.0) if isinstance(m, ImuSample))
        assert (kk, t_ms) == (k, imu.time_boot_ms) and flags & 4 == 0
        emu.receive(armed_command(imu.time_boot_ms, pwm), 0.0)
        emu.update_outputs(0.0)
        emu.step()
        assert rest[0] == pytest.approx(imu.accel_m_s2[0], abs=0.01)
    stop = plant.handle(REQUEST.pack(b"RFWP", 1, 10, 1, N, 0, *pwm, *[0] * (16 - N)))
    assert stop is not None and REPLY.unpack(stop)[3] & 4 and plant.done
    assert np.array_equal(plant.sim.truth.eta, emu.sim.truth.eta)
    assert plant.handle(b"short") is None and plant.stats.ignored_datagrams == 1


def armed_command(t_ms: int, pwm: list[int]) -> bytes:
    link = TopsideLink()
    return link.encode_heartbeat(TopsideHeartbeat(True)) + link.encode_command(
        ThrusterCommand(t_ms, tuple(pwm))
    )


# --------------------------------------------------------------------------- closed loop


def test_paper_reference_through_the_c_firmware_matches_pure_sitl() -> None:
    """The service flies paper-reference through rovfw-host on a pty, with the plant behind it
    (autopilot-sitl --hil --firmware-exec); depth and yaw RMSE within 10 % of the pure SITL."""
    exe = host_firmware()
    config = load_vehicle("leonard")
    scenario = get_scenario("paper-reference")
    rmse: dict[str, dict[str, float]] = {}
    for name, extra in (
        ("sitl", ()),
        ("c firmware", ("--hil", "udpin:127.0.0.1:0", "--firmware-exec", str(exe))),
    ):
        run = SimRun(
            vehicle_path=config.path, seed=1, lockstep=True, scenario=scenario, extra_sitl_args=extra
        )
        result = asyncio.run(fly_sim(run, config))
        axes = result.vehicle.recorder.result()
        assert result.sim_s == pytest.approx(scenario.duration_s, abs=0.1), name
        rmse[name] = {"depth": axes["z"]["rmse"], "yaw": axes["yaw"]["rmse"]}
    print(f"\npaper-reference RMSE, seed 1: {rmse}")
    for axis in ("depth", "yaw"):
        ref = rmse["sitl"][axis]
        assert rmse["c firmware"][axis] == pytest.approx(ref, rel=0.10), axis


def _run_rmse(tmp_path: Path, name: str, hil: tuple[str, ...]) -> dict[str, float]:
    """``autopilot-sitl --link pty:PATH`` (emulated, or the plant behind the C firmware) and
    ``autopilot run`` on PATH flying paper-reference's mission; the RMSE lines ``run`` prints."""
    link = tmp_path / f"tty-{name}"
    mission = tmp_path / "paper-reference.txt"
    mission.write_text(format_wpl(scenario_mission(get_scenario("paper-reference"))))
    sitl_args = ["--link", f"pty:{link}", "--pace", "lockstep", "--scenario", "paper-reference", *hil]
    sitl = subprocess.Popen(
        [sys.executable, "-m", "sitl", *sitl_args],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert sitl.stderr is not None
        banner = sitl.stderr.readline()  # printed once the pty exists: the event we wait on
        assert str(link) in banner and link.is_symlink(), banner
        run = subprocess.run(
            [
                sys.executable, "-m", "autopilot.cli", "run", "--config", "configs/leonard.yaml",
                "--link", f"serial:{link}:115200", "--mission", str(mission), "--arm", "--exit-when-done",
                "--state-dir", str(tmp_path / f"state-{name}"), "--no-tlog",
            ],
            capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL,
        )  # fmt: skip
        assert run.returncode == 0, run.stderr
        assert "mission finished, items reached [0, 1]" in run.stdout
    finally:
        sitl.terminate()
        _, err = sitl.communicate(timeout=30)
    assert sitl.returncode == 0, err
    if hil:
        assert "rovfw-host: stopped:" in err and " 0 lockstep timeouts, 0 CRC errors, 0 dropped bytes" in err
    rows = {
        line.split()[0]: float(line.split()[1])
        for line in run.stdout.splitlines()
        if line[:4] in ("z   ", "yaw ")
    }
    return {"depth": rows["z"], "yaw": rows["yaw"]}


def test_autopilot_run_flies_paper_reference_through_the_c_firmware(tmp_path: Path) -> None:
    """The real ``autopilot run`` on a pty whose other end is rovfw-host, with the plant behind
    it: depth and yaw RMSE within 10 % of the same run against the emulated firmware."""
    exe = host_firmware()
    hil = ("--hil", "udpin:127.0.0.1:0", "--firmware-exec", str(exe))
    rmse = {name: _run_rmse(tmp_path, name, args) for name, args in (("sitl", ()), ("c", hil))}
    print(f"\nautopilot run, paper-reference mission, seed 1: {rmse}")
    for axis in ("depth", "yaw"):
        assert rmse["c"][axis] == pytest.approx(rmse["sitl"][axis], rel=0.10), axis


# --------------------------------------------------------------------------- fuzzing


def _captured_frames() -> list[bytes]:
    """Real frames of both directions: topside commands and heartbeats, firmware samples."""
    top = TopsideLink(pwm=PWM)
    frames = [top.encode_heartbeat(TopsideHeartbeat(a)) for a in (True, False)]
    rng = np.random.default_rng(5)
    for k in range(40):
        frames.append(
            top.encode_command(ThrusterCommand(50 * k, tuple(int(v) for v in rng.integers(1100, 1900, N))))
        )
    emu = FirmwareEmulator(Simulator(PLANT, seed=2), rate_hz=20.0, pwm=PWM, watchdog_s=0.5)
    health = LinkHealth()
    framer = MavlinkFramer(health)
    for _ in range(30):
        frames += [bytes(m.get_msgbuf()) for m in framer.feed(emu.sample())]
        emu.step()
    frames.append(FirmwareLink().encode_heartbeat(FirmwareHeartbeat(True)))
    other = mavlink.MAVLink(None, srcSystem=7, srcComponent=1)
    frames.append(mavlink.MAVLink_servo_output_raw_message(0, 0, *[1900] * 16).pack(other))
    return frames


def _mavlink1(frame: bytes) -> bytes:
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.WIRE_PROTOCOL_VERSION = "1.0"
    return mavlink.MAVLink_heartbeat_message(12, 0, 128, 0, 4, 3).pack(mav, force_mavlink1=True)


def fuzz_stream(n_frames: int, seed: int) -> bytes:
    """``n_frames`` frames: real, bit-flipped, truncated, with a changed length or id, signed,
    MAVLink 1, random bytes (with start bytes sprinkled in), back to back."""
    rnd = random.Random(seed)
    real = _captured_frames()
    out = bytearray()
    for _ in range(n_frames):
        f = bytearray(rnd.choice(real))
        kind = rnd.randrange(8)
        if kind == 1:
            for _ in range(rnd.randint(1, 3)):
                f[rnd.randrange(len(f))] ^= 1 << rnd.randrange(8)
        elif kind == 2:
            f = f[: rnd.randrange(1, len(f))]
        elif kind == 3:
            f[1] = rnd.randrange(256)
        elif kind == 4:
            f[7:10] = bytes(rnd.randrange(256) for _ in range(3))
        elif kind == 5:
            f[2] |= 1  # "signed", with 13 random bytes of signature (or not)
            f += bytes(rnd.randrange(256) for _ in range(rnd.choice((0, 13))))
        elif kind == 6:
            f = bytearray(_mavlink1(bytes(f)))
        elif kind == 7:
            f = bytearray(rnd.randrange(256) for _ in range(rnd.randrange(1, 60)))
            for _ in range(rnd.randint(0, 3)):
                f[rnd.randrange(len(f))] = 0xFD
        out += f
    return bytes(out)


def test_the_c_parser_survives_fuzzing_under_sanitizers_and_counts_like_the_contract(tmp_path: Path) -> None:
    harness = build("fuzz", "fuzz/rovfw-fuzz")
    data = fuzz_stream(FUZZ_FRAMES, seed=11)
    path = tmp_path / "fuzz.bin"
    path.write_bytes(data)
    done = subprocess.run(
        [str(harness), str(path), "7"],
        capture_output=True,
        text=True,
        timeout=300,
        env={
            "ASAN_OPTIONS": "abort_on_error=1:detect_leaks=1",
            "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1",
        },
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "runtime error" not in done.stderr and "Sanitizer" not in done.stderr
    got = dict(kv.split("=") for kv in done.stdout.split())
    health = LinkHealth()
    frames = MavlinkFramer(health).feed(data)
    print(f"\nfuzz: {FUZZ_FRAMES} frames, {len(data)} bytes, C {got}, Python {len(frames)} frames {health}")
    assert int(got["frames"]) == len(frames) > FUZZ_FRAMES // 10  # 1 in 8 is left intact
    assert int(got["crc_errors"]) == health.crc_errors > 0
    assert int(got["dropped_bytes"]) == health.dropped_bytes > 0
    assert int(got["ids_sum"]) == sum(m.get_msgId() + m.get_msgbuf()[1] for m in frames)  # id + wire length


# --------------------------------------------------------------------------- embedded port


def test_the_embedded_port_compiles_with_warnings_as_errors() -> None:
    if shutil.which("avr-gcc") is None or not Path("/usr/lib/avr/include/avr/io.h").exists():
        pytest.skip("no AVR cross compiler: apt-get install gcc-avr avr-libc binutils-avr")
    done = run_make("mega2560")
    assert done.returncode == 0, done.stdout + done.stderr
    print("\n" + done.stdout)
    size = subprocess.run(
        ["avr-size", str(FIRMWARE_DIR / "build/mega2560/rovfw-mega2560.elf")], capture_output=True, text=True
    )
    text, data, bss = (int(v) for v in size.stdout.splitlines()[1].split()[:3])
    assert text + data < 256 * 1024 and data + bss < 8 * 1024  # ATmega2560: 256 KB flash, 8 KB RAM


@pytest.mark.parametrize(
    ("last_command_ms", "heartbeats_ms", "neutral_at_ms"),
    [
        (955, (0, 1000, 2000, 3000), 955 + 501),  # the commands stop: neutral after watchdog_ms
        (3955, (0,), 3001),  # the heartbeats stop: neutral after 3 s
    ],
)
def test_embedded_pace_on_a_simulated_board(
    tmp_path: Path, last_command_ms: int, heartbeats_ms: tuple[int, ...], neutral_at_ms: int
) -> None:
    """rovfw_poll, the Mega port's loop, with a simulated millisecond clock: a sample every
    50 ms stamped with the clock, the watchdog acting to the millisecond (not on sample ticks),
    and the firmware's HEARTBEAT saying whether it applies commands."""
    exe = build("poll", "poll/poll-host")
    link = TopsideLink()
    arrivals: list[tuple[int, bytes]] = [
        (t, link.encode_heartbeat(TopsideHeartbeat(True))) for t in heartbeats_ms
    ]
    arrivals += [
        (50 * k + 5, link.encode_command(ThrusterCommand(50 * k, (1700,) * N)))
        for k in range(last_command_ms // 50 + 1)
    ]
    script = tmp_path / "script.txt"
    script.write_text("".join(f"{t} {data.hex()}\n" for t, data in sorted(arrivals, key=lambda a: a[0])))
    done = subprocess.run([str(exe), str(script), "4000"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    changes = [
        (int(w[1]), [int(v) for v in w[2:]])
        for w in (line.split() for line in lines if line.startswith("pwm "))
    ]
    assert changes == [(0, [1500] * N), (5, [1700] * N), (neutral_at_ms, [1500] * N)]
    received = TopsideLink().receive(bytes.fromhex(lines[-1].split()[1]), 0.0)
    stamps = [m.time_boot_ms for m in received if isinstance(m, ImuSample)]
    assert stamps == list(range(0, 4001, 50))
    heartbeats = [m.armed for m in received if isinstance(m, FirmwareHeartbeat)]
    assert heartbeats == [t < neutral_at_ms and t > 0 for t in range(0, 4001, 1000)]


def ms5803_14ba(c: list[int], d1: int, d2: int) -> tuple[float, float]:
    """The MS5803-14BA datasheet's first and second order compensation (P in 0.1 mbar)."""
    dT = d2 - (c[5] << 8)
    temp = 2000 + ((dT * c[6]) >> 23)
    off = (c[2] << 16) + ((c[4] * dT) >> 7)
    sens = (c[1] << 15) + ((c[3] * dT) >> 8)
    d = temp - 2000
    if temp < 2000:
        t2, off2, sens2 = (3 * dT * dT) >> 33, (3 * d * d) // 2, (5 * d * d) // 8
        if temp < -1500:
            off2 += 7 * (temp + 1500) ** 2
            sens2 += 4 * (temp + 1500) ** 2
    else:
        t2, off2, sens2 = (7 * dT * dT) >> 37, (d * d) // 16, 0
    p = ((((d1 * (sens - sens2)) >> 21) - (off - off2)) >> 15) * 10.0
    return p, (temp - t2) / 100.0


@pytest.mark.parametrize("d2", [8448000, 8100000, 7300000, 9000000])  # 20 °C, below 20, below -15, above
def test_mega_sensor_drivers_against_simulated_devices(d2: int) -> None:
    """The Mega port's MS5803 and MPU-9250 drivers, built for the host (ASan, UBSan) against
    simulated I2C devices: level at rest reads (0, 0, -g) in FRD, a roll rate on the chip's X
    is +p, the AK8963's axes land in FRD, and the pressure is the datasheet's compensation."""
    exe = build("drivers", "drivers/drivers-host")
    prom = [0, 46546, 42845, 29000, 27000, 33000, 28000]
    d1 = 4317260
    done = subprocess.run(
        [str(exe), *map(str, prom[1:]), str(d1), str(d2)], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    words = done.stdout.split()
    values = {words[i]: [float(v) for v in words[i + 1 : i + 4]] for i in (0, 4, 8)}
    assert values["accel"] == pytest.approx([0.0, 0.0, -9.80665], abs=1e-6)
    assert values["gyro"] == pytest.approx([math.radians(66 / 65.5), 0.0, 0.0], abs=1e-6)
    assert values["mag"] == pytest.approx([0.3, -0.15, 0.45], abs=1e-6)  # HY, -HX, HZ × 1.5 mG
    pressure_pa, temperature_c = ms5803_14ba(prom, d1, d2)
    assert float(words[words.index("pressure") + 1]) == pytest.approx(pressure_pa, abs=1e-3)
    assert float(words[words.index("temperature") + 1]) == pytest.approx(temperature_c, abs=1e-3)
    if d2 == 8448000:
        assert (pressure_pa, temperature_c) == (101300.0, 20.0)
    assert int(words[-1]) <= 25  # one D1 + D2 cycle: two conversions of 10 ms


# --------------------------------------------------------------------------- autopilot-sitl --hil


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--link", "serial:/tmp/x", "--firmware-exec", "/bin/true"], "--firmware-exec needs --hil"),
        (["--link", "udpin:127.0.0.1:0", "--hil", "udpin:127.0.0.1:0"], "--link: with --hil"),
        (["--link", "pty:/tmp/x", "--hil", "udpin:127.0.0.1:0"], "pty:PATH with --hil needs --firmware-exec"),
        (["--link", "serial:/tmp/x", "--hil", "tcp:1.2.3.4:5"], "--hil: expected udpin:HOST:PORT"),
    ],
)
def test_hil_arguments_are_checked(args: list[str], message: str) -> None:
    done = subprocess.run([sys.executable, "-m", "sitl", *args], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and message in done.stderr, done.stderr


def test_struct_sizes_match_the_c_side() -> None:
    assert (REQUEST.size, REPLY.size) == (48, 144)
    assert struct.calcsize("<16d") == 128
