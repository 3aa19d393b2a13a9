"""Timer keys, one per robot, in a tournament tree: every state change reads the
earliest timer and replaces it by the same robot's next one.

A key packs (tick, phase, robot) as ``tick << (b + 2) | phase << b | robot``, with ``b``
bits for the robot index (``KernelParams.robot_bits``; shifts, not divisions, because
every state change decodes a key), so taking keys in order processes a tick's
transitions in the order of docs/model.md ("Order within a tick"): phase first, robot
index second. Keys are distinct (each holds its robot), so the earliest is one key.

The tree is an array of ``2 P`` keys, P the power of 2 at or above the number of robots
N (``slots``): robot i's key is leaf ``P + i``, leaves past N hold ``EMPTY``, and every
internal node j holds the smaller of its children ``2 j`` and ``2 j + 1``, so node 1 holds
the earliest timer. Setting a robot's key recomputes the log2(P) nodes above its leaf:
one load and one minimum per level, the same work whatever the keys. (A binary heap
does as many levels, but which of two children is smaller and where a sift stops are
coin tosses to the branch predictor: 1.25-1.5x the cost per state change, most where
timers of every length mix, as under belief sharing; docs/architecture.md.) Cost per
state change is O(log N), which keeps swarms of 10^4 robots affordable.
"""

import numpy as np

from ..codes import LEAVING, MEASURING, NESTING, RETURNING  # noqa: F401 -- the phases, here
from .jit import leaf

# the phases (codes.py) are the state being left when the timer expires (docs/model.md,
# order within a tick): a key's 2 phase bits

#: the key of a leaf no robot holds: after every key (keys use at most 62 bits, layout.py)
EMPTY = np.iinfo(np.int64).max


def slots(n_robots: int) -> int:
    """Length of the tree for ``n_robots`` robots (layout.py allocates it)."""
    return 2 * (1 << max(0, n_robots - 1).bit_length())


@leaf
def make_key(tick, phase, robot, bits):
    return (tick << (bits + 2)) | (phase << bits) | robot


@leaf
def key_tick(key, bits):
    return key >> (bits + 2)


@leaf
def key_phase(key, bits):
    return (key >> bits) & 3


@leaf
def key_robot(key, bits):
    return key & ((1 << bits) - 1)


@leaf
def earliest(h):
    """The earliest key."""
    return h[1]


@leaf
def set_key(h, i, key):
    """Robot i's timer becomes ``key``; the nodes above its leaf are recomputed."""
    j = (h.shape[0] >> 1) + i
    h[j] = key
    while j > 1:
        key = min(key, h[j ^ 1])
        j >>= 1
        h[j] = key


@leaf
def reset(h):
    """Every node EMPTY: no robot has a timer yet."""
    for j in range(h.shape[0]):
        h[j] = EMPTY
