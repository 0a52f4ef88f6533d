"""Parameters under ArduSub's names that QGroundControl's setup pages read without checking.

QGroundControl drives this vehicle with its ArduSub plugin, whose setup pages call
``getParameter`` on these names unguarded (../shared/docs/qgc-ardusub.md §4): a missing one gives
"Parameters are missing from firmware" on every connect. Each one here means what ArduSub's
means, with ArduSub's units; most describe hardware this autopilot does not have or does not
drive, and are then fixed to the one value that says so (any other value is refused with the
reason). docs/parameters.md (generated) lists them with the rest.
"""

from __future__ import annotations

from autopilot.gcs.params import ParamSpec, _int, _real

MOTOR1_FUNCTION = 33
"""ArduPilot's SERVOn_FUNCTION for Motor1 (Motor2 = 34, …)."""
SERVO_FUNCTION_OUTPUTS = range(1, 17)
FLTMODE_DEFAULTS = (19, 0, 2, 16, 3, 9)  # MANUAL, STABILIZE, DEPTH_HOLD, POSHOLD, AUTO, SURFACE


def _fixed(name: str, value: int, label: str, description: str, units: str = "") -> ParamSpec:
    return _int(name, value, value, value, units, description, values=((value, label),))


def ardusub_specs(thruster_count: int) -> list[ParamSpec]:
    """The ArduSub-named parameters, for a vehicle with ``thruster_count`` thrusters on outputs 1…N."""
    specs = [
        # The heading comes from the firmware's IMU fusion; this autopilot calibrates no compass,
        # so it reports none (0) and QGC offers no compass calibration.
        *(
            _fixed(n, 0, "no compass to calibrate", f"ArduSub: device id of compass {i} (0 = none)")
            for i, n in enumerate(("COMPASS_DEV_ID", "COMPASS_DEV_ID2", "COMPASS_DEV_ID3"), start=1)
        ),
        # Measured at rest by the simple accelerometer calibration (PREFLIGHT_CALIBRATION param5 = 4,
        # autopilot.gcs.accel_cal) and subtracted from every sample by the estimator. QGC counts
        # all three at 0 as "accelerometer not calibrated" (APMSensorsComponent::accelSetupNeeded).
        *(
            _real(
                f"INS_ACCOFFS_{a}",
                0.0,
                -3.5,
                3.5,
                "m/s/s",
                f"ArduSub: accelerometer offset {a}, subtracted from the IMU (0 0 0: not calibrated)",
            )
            for a in "XYZ"
        ),
        _fixed("ARMING_CHECK", 1, "all", "ArduSub: pre-arm checks (1 = all; every check always runs)"),
        _fixed(
            "BATT_MONITOR",
            4,
            "analog voltage and current",
            "ArduSub: battery monitor (the firmware reports voltage and current)",
        ),
        _fixed(
            "BATT_CAPACITY", 0, "unknown", "ArduSub: battery capacity (0: not known, no remaining %)", "mAh"
        ),
        # The firmware reports the leak; its pin and logic are the firmware's business.
        _fixed("LEAK1_PIN", 0, "reported by the firmware", "ArduSub: leak detector 1 pin (meaningless here)"),
        _fixed(
            "LEAK1_LOGIC", 0, "reported by the firmware", "ArduSub: leak detector 1 logic (meaningless here)"
        ),
        # QGC's Safety page and failsafe summary (APMSafetyComponentSub.qml,
        # APMFailsafesComponentSummarySub.qml). FS_PILOT_* act (autopilot.gcs.failsafe).
        _int(
            "FS_PILOT_INPUT",
            1,
            0,
            2,
            "",
            "ArduSub: action when no MANUAL_CONTROL for FS_PILOT_TIMEOUT while armed (once heard)",
            values=((0, "Disabled"), (1, "Warning only"), (2, "Disarm")),
        ),
        _real(
            "FS_PILOT_TIMEOUT",
            3.0,
            0.1,
            3.0,
            "s",
            "ArduSub: pilot input failsafe timeout (the sticks go neutral after min(1 s, this))",
        ),
        # The firmware has no enclosure pressure or temperature sensor and the estimator is no EKF:
        # ArduSub's failsafes on them are fixed to disabled, their thresholds to ArduSub's defaults.
        _fixed("FS_PRESS_ENABLE", 0, "Disabled", "ArduSub: enclosure pressure failsafe (no sensor)"),
        _real("FS_PRESS_MAX", 105e3, 105e3, 105e3, "Pa", "ArduSub: enclosure pressure limit (unused)"),
        _fixed("FS_TEMP_ENABLE", 0, "Disabled", "ArduSub: enclosure temperature failsafe (no sensor)"),
        _real("FS_TEMP_MAX", 62.0, 62.0, 62.0, "degC", "ArduSub: enclosure temperature limit (unused)"),
        _fixed("FS_EKF_ACTION", 0, "Disabled", "ArduSub: EKF failsafe (no EKF: a complementary filter)"),
        _real("FS_EKF_THRESH", 0.8, 0.8, 0.8, "", "ArduSub: EKF variance threshold (unused)"),
        # No RC receiver: flight-mode switch positions mean nothing; QGC's Flight Modes page reads them.
        *(
            _fixed(f"FLTMODE{i}", mode, "no RC mode switch", f"ArduSub: RC mode switch position {i} (unused)")
            for i, mode in enumerate(FLTMODE_DEFAULTS, start=1)
        ),
    ]
    from autopilot.gcs.buttons import button_specs  # buttons builds on autopilot.gcs.params too

    specs += button_specs()  # BTNn_FUNCTION / BTNn_SFUNCTION: QGC's Buttons page shows only these
    for n in SERVO_FUNCTION_OUTPUTS:
        if n <= thruster_count:
            value, label = MOTOR1_FUNCTION + n - 1, f"Motor{n}"
        else:
            value, label = 0, "disabled (no lights or mount fitted)"
        specs.append(_fixed(f"SERVO{n}_FUNCTION", value, label, f"ArduSub: what output {n} drives"))
    return specs
