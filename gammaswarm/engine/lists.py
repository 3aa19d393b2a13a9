"""Unordered lists of robot ids with O(1) add and remove (the nest, each area's visitors).

``lst`` holds the ids, ``pos[i]`` where robot i stands; a robot is in one list at a time,
so one ``pos`` array serves all lists."""

from .jit import step


@step
def add(lst, pos, n, i):
    """Append robot i to a list of length n; returns the new length."""
    lst[n] = i
    pos[i] = n
    return n + 1


@step
def remove(lst, pos, n, i):
    """Swap-remove robot i from a list of length n; returns the new length."""
    p = pos[i]
    last = lst[n - 1]
    lst[p] = last
    pos[last] = p
    return n - 1
