"""Timeseries rows and the termination test, read off the per-opinion counts."""

from .jit import leaf, step

CONSENSUS, OPINION, TIMEOUT, EXTINCT = 0, 1, 2, 3  # result.REASONS


@step
def write_row(st, out, rk, r, tick):
    """Append (or, for the same tick, overwrite) a timeseries row with the current state."""
    lost = st.heap.shape[1] - rk.n[r, 0]  # robots lost so far (failures.py)
    _row(out.ts_tick[r], out.ts_counts[r], out.ts_events[r], rk.ts_lost[r], out.ts_len, r,
         st.cnt[r], tick, out.events_observed[r], lost)


@leaf
def _row(ts_tick, ts_counts, ts_events, ts_lost, ts_len, r, cnt, tick, events, lost):
    # a leaf (compiled once for every run loop): rows are rare, and the loop writes them
    # from three places
    n = ts_len[r]
    if n > 0 and ts_tick[n - 1] == tick:
        n -= 1
    ts_tick[n] = tick
    for k in range(cnt.shape[0]):
        ts_counts[n, k] = cnt[k]
    ts_events[n] = events
    ts_lost[n] = lost
    ts_len[r] = n + 1


@step
def terminated(st, rk, r, kp):
    """Reason code if the run stops now (checked at the end of a tick), else -1."""
    K = kp.n_areas
    alive = rk.n[r, 0]  # failures.ALIVE
    if alive == 0:
        return EXTINCT
    if kp.termination == 0:
        for k in range(K):
            if st.cnt[r, k] == alive:  # every survivor (failures.py)
                return CONSENSUS
    elif kp.termination == 1:
        if st.cnt[r, K] == 0:
            return OPINION
    return -1


@step
def log_event(st, out, r, k, tick):
    """Append a world event (tick, area, robots measuring there) to the events table."""
    e = out.e_len[r]
    if e < out.e_tick.shape[1]:
        out.e_tick[r, e] = tick
        out.e_area[r, e] = k
        out.e_watch[r, e] = st.n_meas[r, k]
    out.e_len[r] = e + 1
