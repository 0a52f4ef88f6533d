"""MAVProxy with `signing setup PASSPHRASE` flies the CI mission against a signing vehicle.

`autopilot sim --serve --signing-key FILE` (the file written as `autopilot keygen` writes it:
SHA-256 of the passphrase) waits disarmed; MAVProxy (headless, as in test_mavproxy.py) hears
the vehicle, is given the passphrase by `signing setup` — its SETUP_SIGNING offer is unsigned,
so the vehicle drops it, and MAVProxy signs everything from then on — fetches the parameters,
loads the five-item mission, arms and flies it in AUTO. A pymavlink listener behind MAVProxy's
``--out`` checks every MISSION_ITEM_REACHED arrives in order.
"""

from __future__ import annotations

import os
import re
import shutil
import sys
from pathlib import Path

import pytest

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil

from autopilot.gcs.signing import passphrase_to_key
from autopilot.gcs.signing_files import write_key_file
from tests.gcs_helpers import watch_mission
from tests.helpers import Proc, free_udp_port
from tests.test_mavproxy import LAST_DEPTH_M, MISSION, PARAM_COUNT

MAVPROXY = shutil.which("mavproxy.py")
pytestmark = pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy is not installed (see README)")
PASSPHRASE = "ci-signing-passphrase-4bZ7"


def test_mavproxy_with_signing_setup_flies_the_mission(tmp_path: Path) -> None:
    key = tmp_path / "signing.key"
    write_key_file(key, passphrase_to_key(PASSPHRASE), overwrite=False)
    port, out_port = free_udp_port(), free_udp_port()
    listener = mavutil.mavlink_connection(f"udpin:127.0.0.1:{out_port}", source_system=254)
    vehicle = Proc(
        [
            sys.executable,
            "-m",
            "autopilot.cli",
            "sim",
            "--serve",
            "--speed",
            "5",
            "--gcs",
            f"udpout:127.0.0.1:{port}",
            "--state-dir",
            str(tmp_path / "state"),
            "--signing-key",
            str(key),
        ]
    )
    vehicle.wait_for("serving leonard", 30)
    assert MAVPROXY is not None
    mp = Proc(
        [
            MAVPROXY,
            f"--master=udpin:127.0.0.1:{port}",
            f"--out=udpout:127.0.0.1:{out_port}",
            "--no-state",
            "--default-modules=link,wp,param,cmdlong,mode,arm,signing",
            "--cmd=set param_ftp False",
        ],
        stdin=True,
    )
    try:
        mp.wait_for("Detected vehicle 1:1", 60)
        mp.send(f"signing setup {PASSPHRASE}")
        mp.wait_for("Setup signing key", 20)
        mp.send("param fetch")  # a fetch sent before the key was set went out unsigned: dropped
        mp.wait_for(f"Received {PARAM_COUNT} parameters", 90)
        mp.send(f"wp load {MISSION}")
        mp.wait_for("Sent all 7 waypoints", 30)  # the home line, then six
        mp.wait_for("TYPE_MISSION: ACCEPTED", 30)
        mp.send("arm throttle")
        mp.wait_for("ARMED", 20)
        mp.send("mode AUTO")
        reached, depth_m, _ = watch_mission(listener)
        assert reached == [1, 2, 3, 5, 6]  # ArduSub numbering: home is 0
        assert depth_m is not None and abs(depth_m - LAST_DEPTH_M) <= 0.05
    finally:
        mp.stop()
        assert vehicle.stop() == 0
        listener.close()
    out = vehicle.output()
    line = next(x for x in reversed(out.splitlines()) if "gcs security:" in x)
    counts = {k: int(v) for k, v in re.findall(r"(\w+)=(\d+)", line)}
    print(line)
    # MAVProxy's frames before `signing setup` (and its unsigned SETUP_SIGNING) were dropped;
    # everything that flew the mission was signed
    assert counts["unsigned"] >= 1 and counts["signed"] >= 20  # measured: 1 and 35
    assert counts["bad_signature"] == 0 and counts["replayed"] == 0
    assert "Traceback" not in out
