"""Binary min-heap of int64 timer keys, one entry per robot.

A key packs (tick, phase, robot) as ``tick << (b + 2) | phase << b | robot``, with ``b``
bits for the robot index (``KernelParams.robot_bits``; shifts, not divisions, because
every state change decodes a key), so popping keys
in order processes a tick's transitions in the order of docs/model.md ("Order within a
tick"): phase first, robot index second. Every robot always has exactly one pending
timer, so the heap never grows: a transition replaces the top with the robot's next key.
Cost per state change is O(log N), which keeps swarms of 10^4 robots affordable.
"""

from .jit import leaf

# phase = the state being left when the timer expires (docs/model.md, order within a tick)
NESTING, MEASURING, LEAVING, RETURNING = 0, 1, 2, 3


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
def _sift_down(h, i, key):
    """Place ``key`` at slot i or below, moving smaller children up."""
    n = h.shape[0]
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and h[c + 1] < h[c]:
            c += 1
        if h[c] >= key:
            break
        h[i] = h[c]
        i = c
    h[i] = key


@leaf
def replace_top(h, key):
    """Replace the smallest key by ``key`` and restore the heap."""
    _sift_down(h, 0, key)


@leaf
def build(h):
    """Turn an arbitrary array of keys into a heap (Floyd's method)."""
    for start in range(h.shape[0] // 2 - 1, -1, -1):
        _sift_down(h, start, h[start])


@leaf
def increase_key(h, i, key):
    """Raise the key at slot i to ``key`` (>= the old one) and restore the heap (failures.py:
    a destroyed robot's timer is pushed past every tick)."""
    _sift_down(h, i, key)
