"""engine/ref.py: the run loop's references to its named tuples read and write the
same buffers and scalars as the tuples themselves, and refuse what they cannot do."""

from collections import namedtuple

import numpy as np
import pytest
from numba import njit
from numba.core.errors import TypingError

from gammaswarm.engine.ref import ref

Pair = namedtuple("Pair", ["flag", "scale", "buf", "other"])


@njit(inline="always")
def _bump(p, i):
    p.buf[i] += p.scale
    return p.flag


@njit
def _through_ref(p_, i):
    p = ref(p_)
    hit = _bump(p, i)          # an inlined sub-step receives the reference
    return hit, p.other[0] + p.buf[i]


def test_fields_read_and_buffers_written_through_a_reference():
    p = Pair(True, 2.5, np.zeros(3), np.array([10.0]))
    hit, total = _through_ref(p, 1)
    assert hit is True
    assert total == 12.5
    assert p.buf.tolist() == [0.0, 2.5, 0.0]     # the caller's own buffer changed


@njit
def _unknown_field(p_):
    return ref(p_).missing


@njit
def _not_a_named_tuple(x):
    return ref(x)


def test_unknown_fields_and_other_types_are_refused_when_compiling():
    with pytest.raises(TypingError, match="missing"):
        _unknown_field(Pair(True, 1.0, np.zeros(1), np.zeros(1)))
    with pytest.raises(TypingError):
        _not_a_named_tuple((1, 2.0))
