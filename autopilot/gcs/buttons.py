"""Joystick buttons as ArduSub flies them: MANUAL_CONTROL.buttons through BTNn_FUNCTION/SFUNCTION.

QGroundControl sends a Sub's raw button presses as the 16-bit ``buttons`` field of
MANUAL_CONTROL and lets the pilot assign them only through ``BTN<n>_FUNCTION`` and
``BTN<n>_SFUNCTION`` (../shared/docs/qgc-ardusub.md §5). As in ArduSub (``AP_JSButton``,
``Sub::handle_jsbutton_press``): a function acts on the press (the 0 → 1 edge of its bit); while
a button whose function is *shift* is held, the other buttons act with their shift function.

Function numbers and defaults are ArduSub's. This vehicle does: arm toggle, arm, disarm, the
modes it has (MANUAL, STABILIZE, DEPTH_HOLD, POSHOLD, AUTO, GUIDED; ACRO and CIRCLE are refused
as a mode request is), and pilot gain toggle/up/down (JS_GAIN_MIN 0.25 … JS_GAIN_MAX 1.0 in
JS_GAIN_STEPS 4 steps, ArduSub's defaults; the gain is PILOT_GAIN at start and is not saved).
Everything else in ArduSub's list (mount, camera, lights, trims, input hold, relays, servos,
custom) is accepted as a value but has nothing to act on here: a press is answered with a
STATUSTEXT saying so. Sans-IO: presses in, :class:`ButtonAction` out.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum

from autopilot.gcs.params import ParamSpec, _int

BUTTON_COUNT = 16


class ButtonFunction(IntEnum):
    """ArduSub's JSButton::button_function_t (libraries/AP_JSButton/AP_JSButton.h)."""

    NONE = 0
    SHIFT = 1
    ARM_TOGGLE = 2
    ARM = 3
    DISARM = 4
    MODE_MANUAL = 5
    MODE_STABILIZE = 6
    MODE_DEPTH_HOLD = 7
    MODE_POSHOLD = 8
    MODE_AUTO = 9
    MODE_CIRCLE = 10
    MODE_GUIDED = 11
    MODE_ACRO = 12
    MOUNT_CENTER = 21
    MOUNT_TILT_UP = 22
    MOUNT_TILT_DOWN = 23
    CAMERA_TRIGGER = 24
    CAMERA_SOURCE_TOGGLE = 25
    MOUNT_PAN_RIGHT = 26
    MOUNT_PAN_LEFT = 27
    LIGHTS1_CYCLE = 31
    LIGHTS1_BRIGHTER = 32
    LIGHTS1_DIMMER = 33
    LIGHTS2_CYCLE = 34
    LIGHTS2_BRIGHTER = 35
    LIGHTS2_DIMMER = 36
    GAIN_TOGGLE = 41
    GAIN_INC = 42
    GAIN_DEC = 43
    TRIM_ROLL_INC = 44
    TRIM_ROLL_DEC = 45
    TRIM_PITCH_INC = 46
    TRIM_PITCH_DEC = 47
    INPUT_HOLD_TOGGLE = 48
    ROLL_PITCH_TOGGLE = 49


MODE_OF: dict[ButtonFunction, int] = {  # function → ArduSub custom_mode
    ButtonFunction.MODE_MANUAL: 19,
    ButtonFunction.MODE_STABILIZE: 0,
    ButtonFunction.MODE_DEPTH_HOLD: 2,
    ButtonFunction.MODE_POSHOLD: 16,
    ButtonFunction.MODE_AUTO: 3,
    ButtonFunction.MODE_CIRCLE: 7,
    ButtonFunction.MODE_GUIDED: 4,
    ButtonFunction.MODE_ACRO: 1,
}
F = ButtonFunction
DEFAULTS: tuple[tuple[ButtonFunction, ButtonFunction], ...] = (  # ArduSub's joystick.cpp
    (F.NONE, F.NONE),
    (F.MODE_MANUAL, F.NONE),
    (F.MODE_DEPTH_HOLD, F.NONE),
    (F.MODE_STABILIZE, F.NONE),
    (F.DISARM, F.NONE),
    (F.SHIFT, F.NONE),
    (F.ARM, F.NONE),
    (F.MOUNT_CENTER, F.NONE),
    (F.INPUT_HOLD_TOGGLE, F.NONE),
    (F.MOUNT_TILT_DOWN, F.MOUNT_PAN_LEFT),
    (F.MOUNT_TILT_UP, F.MOUNT_PAN_RIGHT),
    (F.GAIN_INC, F.TRIM_PITCH_DEC),
    (F.GAIN_DEC, F.TRIM_PITCH_INC),
    (F.LIGHTS1_DIMMER, F.TRIM_ROLL_DEC),
    (F.LIGHTS1_BRIGHTER, F.TRIM_ROLL_INC),
    (F.NONE, F.NONE),
)
GAIN_MIN, GAIN_MAX, GAIN_STEPS = 0.25, 1.0, 4  # ArduSub JS_GAIN_MIN/MAX/STEPS defaults
_VALUES = tuple((int(f), f.name.lower()) for f in ButtonFunction)


def button_specs() -> list[ParamSpec]:
    """BTN0..15_FUNCTION and _SFUNCTION, ArduSub's numbers and defaults."""
    specs = []
    for n, (function, shifted) in enumerate(DEFAULTS):
        specs.append(
            _int(f"BTN{n}_FUNCTION", int(function), 0, 0, "", f"Joystick button {n}", values=_VALUES)
        )
        specs.append(
            _int(
                f"BTN{n}_SFUNCTION", int(shifted), 0, 0, "", f"Joystick button {n} with shift", values=_VALUES
            )
        )
    return specs


@dataclass(frozen=True)
class ButtonAction:
    """A press to act on: the function and the button it came from."""

    function: ButtonFunction
    button: int


def next_gain(gain: float, function: ButtonFunction) -> float:
    """The pilot gain after GAIN_INC, GAIN_DEC or GAIN_TOGGLE (ArduSub's steps)."""
    step = (GAIN_MAX - GAIN_MIN) / max(GAIN_STEPS - 1, 1)
    if function == ButtonFunction.GAIN_INC:
        return min(gain + step, GAIN_MAX)
    if function == ButtonFunction.GAIN_DEC:
        return max(gain - step, GAIN_MIN)
    return GAIN_MIN if gain >= GAIN_MAX - 1e-6 else GAIN_MAX  # toggle: ArduSub flips min/max


class JoystickButtons:
    """Edge detection and shift over the 16-bit mask; functions read from ``param`` each press."""

    def __init__(self, param: Callable[[str], float]) -> None:
        self._param = param
        self._held = 0

    def _function(self, button: int, shift: bool) -> ButtonFunction:
        raw = int(self._param(f"BTN{button}_{'S' if shift else ''}FUNCTION"))
        try:
            return ButtonFunction(raw)
        except ValueError:
            return ButtonFunction.NONE

    def update(self, buttons: int) -> list[ButtonAction]:
        """The presses in this MANUAL_CONTROL, in button order."""
        mask = int(buttons) & 0xFFFF
        pressed = mask & ~self._held
        self._held = mask
        shift = any(
            mask >> n & 1 and self._function(n, False) == ButtonFunction.SHIFT for n in range(BUTTON_COUNT)
        )
        out = []
        for n in range(BUTTON_COUNT):
            if pressed >> n & 1:
                function = self._function(n, shift and self._function(n, False) != ButtonFunction.SHIFT)
                if function not in (ButtonFunction.NONE, ButtonFunction.SHIFT):
                    out.append(ButtonAction(function, n))
        return out
