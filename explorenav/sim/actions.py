"""The six motion primitives of the paper (EmbodiedQA / House3D action space)."""

from __future__ import annotations

from enum import IntEnum

from explorenav.constants import STEP_M, TURN_RAD


class Action(IntEnum):
    FORWARD = 0
    BACKWARD = 1
    STRAFE_LEFT = 2
    STRAFE_RIGHT = 3
    TURN_LEFT = 4
    TURN_RIGHT = 5


ACTION_NAMES: tuple[str, ...] = tuple(a.name.lower() for a in Action)
NUM_ACTIONS = len(Action)

# Commanded motion in the robot frame: (forward_m, left_m, dyaw_rad).
MOTION: dict[Action, tuple[float, float, float]] = {
    Action.FORWARD: (STEP_M, 0.0, 0.0),
    Action.BACKWARD: (-STEP_M, 0.0, 0.0),
    Action.STRAFE_LEFT: (0.0, STEP_M, 0.0),
    Action.STRAFE_RIGHT: (0.0, -STEP_M, 0.0),
    Action.TURN_LEFT: (0.0, 0.0, TURN_RAD),
    Action.TURN_RIGHT: (0.0, 0.0, -TURN_RAD),
}


def action_from_name(name: str) -> Action:
    try:
        return Action[name.upper()]
    except KeyError:
        raise ValueError(f"unknown action {name!r} (expected one of {', '.join(ACTION_NAMES)})") from None
