"""Timeseries rows and the termination test, read off the per-opinion counts; the events
and trace logs."""

from .. import codes
from .jit import cold
from .paths import count


@cold
def write_row(st, out, rk, r, tick):
    """Append (or, for the same tick, overwrite) a timeseries row with the current state."""
    n = out.ts_len[r]
    if n > 0 and out.ts_tick[r, n - 1] == tick:
        n -= 1
    out.ts_tick[r, n] = tick
    for k in range(st.cnt.shape[1]):
        out.ts_counts[r, n, k] = st.cnt[r, k]
    out.ts_events[r, n] = out.events_observed[r]
    rk.ts_lost[r, n] = st.phase.shape[1] - rk.n[r, codes.ALIVE]  # robots lost so far (failures.py)
    out.ts_len[r] = n + 1


@cold
def terminated(st, rk, r, kp):
    """Reason code (codes.REASONS) if the run stops now (checked at the end of a tick),
    else codes.RUNNING."""
    K = count(kp)  # options
    alive = rk.n[r, codes.ALIVE]
    if alive == 0:
        return codes.EXTINCT
    if kp.termination == codes.STOP_CONSENSUS:
        for k in range(K):
            if st.cnt[r, k] == alive:  # every survivor (failures.py)
                return codes.CONSENSUS
    elif kp.termination == codes.STOP_OPINION:
        if st.cnt[r, K] == 0:
            return codes.OPINION
    return codes.RUNNING


@cold
def log_event(st, out, r, k, tick, kp):
    """Append a world event (tick, area, robots measuring there) to the events table; with
    cues k is the unit k * n_cues + c (engine.run_batch splits it into area and cue)."""
    e = out.e_len[r]
    if e < out.e_tick.shape[1]:
        out.e_tick[r, e] = tick
        out.e_area[r, e] = k
        out.e_watch[r, e] = st.n_meas[r, k // kp.n_cues]
    out.e_len[r] = e + 1


@cold
def log_change(st, out, r, i, t, phase):
    """Append robot i's state change at tick t to the trace: its new phase, the area it
    travels to, measures or returns from (-1 when the new phase is nesting), and its
    opinion after the change. Past the buffer only the count grows (a repetition whose
    count exceeds the buffer is rerun with room)."""
    n = out.tr_len[r]
    if n < out.tr.shape[1]:
        out.tr[r, n, 0] = t
        out.tr[r, n, 1] = i
        out.tr[r, n, 2] = phase
        out.tr[r, n, 3] = codes.NO_AREA if phase == codes.NESTING else st.target[r, i]
        out.tr[r, n, 4] = st.opinion[r, i]
    out.tr_len[r] = n + 1
