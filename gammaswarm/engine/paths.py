"""Options that are paths over several areas (issue 23, part 2; docs/model.md, "Paths").

With ``paths`` the areas are segments and the options are the paths: robots vote on them,
hold opinions about them and are scored on them. Beliefs stay per segment (``st.a``,
``st.b``, ``st.lo``, ``st.hi``: the segment's own interval, which sets its t_obs); each
path has its interval (``st.opt_lo``, ``st.opt_hi``, and ``st.opt_sep_lo``,
``st.opt_sep_hi`` at separation_level) from the Gamma moment matching of composite.py
over its segments, weights 1. A one-segment path's interval is its segment's itself (bit
for bit today's). A visit to path p measures its segments in order (``st.option``: the
path, ``st.seg_pos``: the position of the segment measured, ``st.target``: that segment).

Every function here is called behind ``kp.paths_on`` (a switch of the "composite" group),
so a loop with the group off has none of this code.
"""

from .jit import step

from .choice import argmin_random, separated
from .choice import widest as widest_of
from .composite import matched_interval


@step
def count(kp):
    """The number of options: the paths, or (the switch off) the areas."""
    if kp.paths_on:
        return kp.n_options
    return kp.n_areas


@step
def refresh_option(st, r, i, p, tab, kp):
    """Recompute path p's interval(s) for robot i from its segments' beliefs."""
    n = kp.path_len[p]
    if n == 1:
        k = kp.path_segs[p, 0]
        st.opt_lo[r, i, p] = st.lo[r, i, k]
        st.opt_hi[r, i, p] = st.hi[r, i, k]
        if kp.sep_distinct:
            st.opt_sep_lo[r, i, p] = st.sep_lo[r, i, k]
            st.opt_sep_hi[r, i, p] = st.sep_hi[r, i, k]
        return
    lo, hi = matched_interval(st.a[r, i], st.b[r, i], kp.path_segs[p], kp.path_w, n, tab,
                              kp.p_hi, kp.p_lo)
    st.opt_lo[r, i, p] = lo
    st.opt_hi[r, i, p] = hi
    if kp.sep_distinct:
        lo, hi = matched_interval(st.a[r, i], st.b[r, i], kp.path_segs[p], kp.path_w, n, tab[2:],
                                  kp.sep_p_hi, kp.sep_p_lo)
        st.opt_sep_lo[r, i, p] = lo
        st.opt_sep_hi[r, i, p] = hi


@step
def refresh_segment(st, r, i, k, tab, kp):
    """Segment k's belief changed (its own interval already recomputed): recompute the
    interval of every path holding it."""
    for j in range(kp.seg_n_opts[k]):
        refresh_option(st, r, i, kp.seg_opts[k, j], tab, kp)


@step
def refresh_all(st, r, i, tab, kp):
    for p in range(kp.n_options):
        refresh_option(st, r, i, p, tab, kp)


@step
def opinion(st, r, i, kp):
    """The path whose lower end (at separation_level) exceeds every other path's upper
    end; codes.UNDECIDED if none (belief.opinion_of over paths)."""
    return separated(st.opt_sep_lo[r, i], st.opt_sep_hi[r, i], kp.n_options)


@step
def widest(st, r, i, kp):
    return widest_of(st.opt_lo[r, i], st.opt_hi[r, i], kp.n_options)


@step
def warm_target(st, r, i, kp, scratch):
    """Warm-up: the path whose least-sampled segment has the fewest samples (``st.known``),
    ties uniformly at random; ``scratch`` (the vote tally, unused in warm-up) holds each
    path's least count."""
    P = kp.n_options
    for p in range(P):
        least = st.known[r, i, kp.path_segs[p, 0]]
        for j in range(1, kp.path_len[p]):
            least = min(least, st.known[r, i, kp.path_segs[p, j]])
        scratch[p] = least
    return argmin_random(scratch, P, st.rng[r])


@step
def begin(st, r, i, p):
    """Robot i sets out on path p: its first segment is the target."""
    st.option[r, i] = p
    st.seg_pos[r, i] = 0
    st.path_n[r, i] = 0


@step
def next_segment(st, r, i, kp):
    """After a segment's measurement: move on to the path's next segment (True, the target
    set), or False after its last (the visit counts for the path)."""
    p = st.option[r, i]
    j = st.seg_pos[r, i] + 1
    if j < kp.path_len[p]:
        st.seg_pos[r, i] = j
        st.target[r, i] = kp.path_segs[p, j]
        return True
    st.opt_visits[r, i, p] += 1
    return False
