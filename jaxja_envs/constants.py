"""MiniGrid's integer codes, direction vectors and per-type properties.

The codes are the observation contract (design.md): every cell is (type, colour, state).
"""

import numpy as np

# Object types (MiniGrid OBJECT_TO_IDX).
UNSEEN, EMPTY, WALL, FLOOR, DOOR, KEY, BALL, BOX, GOAL, LAVA, AGENT = range(11)
OBJECT_NAMES = ("unseen", "empty", "wall", "floor", "door", "key", "ball", "box", "goal",
                "lava", "agent")
NUM_TYPES = 11

# Colours (MiniGrid COLOR_TO_IDX).
RED, GREEN, BLUE, PURPLE, YELLOW, GREY = range(6)
COLOR_NAMES = ("red", "green", "blue", "purple", "yellow", "grey")
NUM_COLORS = 6

# Door states.
DOOR_OPEN, DOOR_CLOSED, DOOR_LOCKED = 0, 1, 2

# Actions (MiniGrid Actions enum).
LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE, DONE = range(7)
ACTION_NAMES = ("left", "right", "forward", "pickup", "drop", "toggle", "done")
NUM_ACTIONS = 7

# Directions: 0 right (+x), 1 down (+y), 2 left, 3 up; vectors are (dx, dy).
DIR_TO_VEC = np.array([[1, 0], [0, 1], [-1, 0], [0, -1]], dtype=np.int32)

# Static per-type properties, indexed by type code. Open doors overlap through their state,
# handled where the state is known; goal and lava are entered (they end the agent's run).
CAN_OVERLAP = np.zeros(NUM_TYPES, dtype=bool)
CAN_OVERLAP[[EMPTY, FLOOR, GOAL, LAVA]] = True
CAN_PICKUP = np.zeros(NUM_TYPES, dtype=bool)
CAN_PICKUP[[KEY, BALL, BOX]] = True

EMPTY_CELL = np.array([EMPTY, 0, 0], dtype=np.uint8)
WALL_CELL = np.array([WALL, GREY, 0], dtype=np.uint8)
CLUTTER_CELL = WALL_CELL  # the variants' clutter: grey walls at random cells


def box_contents_code(obj_type: int, color: int) -> int:
    """A box stores its contents in its state channel as type * 8 + colour (0: empty box).

    Observations show a box's state as 0, as MiniGrid's encoding does.
    """
    return 0 if obj_type in (UNSEEN, EMPTY) else obj_type * 8 + color
