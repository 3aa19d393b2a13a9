"""The second reading study's switches (issue 10): ``adopt_rule``, ``base_timer``,
``base_rule``, ``separation_level``.

Exact checks only (no statistics; the engine is held to the twin on the scenarios
``sticky``, ``sticky_sharing``, ``separation_level``, ``separation_sharing``,
``baseline_timer``, ``baseline_rule``, ``baseline_per_area`` in tests/test_agreement.py):

* the defaults, given explicitly, give the same tables as leaving them out (and
  ``separation_level == ci_level`` computed through the two-interval path gives the
  same tables as the one-interval path), so today's tables are unchanged;
* each rule, by hand: the adoption truth table on the engine's functions and the twin's;
  the separation level changes opinions and nothing else; the baseline's timers
  replayed exactly; the baseline's events rule replayed from the twin's visit log;
* bad values: one line, exit code 2.
"""

from __future__ import annotations

import math
import sys
from collections import deque, namedtuple
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from typer.testing import CliRunner

import gammaswarm as gs
import gammaswarm.reference as ref
from gammaswarm.cli import _register_subcommands, app
from gammaswarm import codes
from gammaswarm.engine import adoption, kernel, layout, quantile
from gammaswarm.params import ConfigError, make_params
from gammaswarm.engine.failures import breakdown_schedule
from gammaswarm.seeding import rep_generator, rep_states, sense_states, world_states

sys.path.insert(0, str(Path(__file__).parent))
from scenarios import SCENARIOS  # noqa: E402

DEFAULTS = dict(adopt_rule="belief_change", base_timer="shared", base_rule="pooled")
TABLES = ("runs", "timeseries", "samples", "robots")


def assert_same_tables(r1, r2, skip_columns=()):
    for name in TABLES:
        t1, t2 = getattr(r1, name), getattr(r2, name)
        assert (t1 is None) == (t2 is None), name
        if t1 is None:
            continue
        cols = [c for c in t1.columns if c not in skip_columns]
        pd.testing.assert_frame_equal(t1[cols].reset_index(drop=True),
                                      t2[cols].reset_index(drop=True), check_exact=True)


def sim(cfg, engine="fast", reps=6, seed=3, **kw):
    return gs.simulate(cfg, reps=reps, seed=seed, engine=engine, samples=True, robots=True, **kw)


# ================================================================ defaults keep the tables

@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("name", ["vote_adopt", "sharing_easy", "baseline_easy", "three_areas"])
def test_defaults_given_explicitly_change_nothing(engine, name):
    cfg = SCENARIOS[name] | dict(max_ticks=20_000)
    implicit = sim(cfg, engine)
    explicit = sim(cfg | DEFAULTS | dict(separation_level=cfg.get("ci_level", 0.95)), engine)
    assert_same_tables(implicit, explicit)
    assert (implicit.runs["separation_level"] == 0.95).all()


@pytest.mark.parametrize("preset", ["paper", "literal"])
def test_paper_grid_points_unchanged_by_explicit_defaults(preset):
    """Full-size points (50 robots, the paper's constants), every algorithm."""
    for alg in ("dmmd", "dmmd_sharing", "dmmd_high_prior", "baseline"):
        cfg = dict(preset=preset, algorithm=alg, env="difficult", max_ticks=600_000)
        a = gs.simulate(cfg, reps=3, seed=5, robots=True)
        b = gs.simulate(cfg | DEFAULTS | dict(separation_level=0.95), reps=3, seed=5, robots=True)
        assert_same_tables(a, b)


def test_second_interval_path_at_the_same_level_changes_nothing():
    """separation_level == ci_level skips the second quantile (the opinion test reads
    lo, hi). Forcing the two-interval path at the same level must give the same run."""
    p = make_params(SCENARIOS["sharing_easy"] | dict(vote_adopt=True, max_ticks=20_000))
    reps = 5
    states = (rep_states(3, 0, 0, reps), world_states(3, 0, reps, p.n_areas), sense_states(3, 0, 0, reps))

    def run(distinct: bool):
        kp = layout.kernel_params(p, rec_samples=False)
        st = layout.allocate_state(p, reps, *states)
        assert st.sep_lo is st.lo and st.sep_hi is st.hi
        if distinct:
            kp = kp._replace(sep_distinct=True)
            st = st._replace(sep_lo=np.zeros_like(st.lo), sep_hi=np.zeros_like(st.hi))
        out = layout.allocate_output(p, reps, 0)
        rk = layout.allocate_risk(p, reps, (np.zeros((reps, 4), np.uint64),
                                            *breakdown_schedule(p, 3, 0, reps)))
        tab = quantile.run_tables(p.ci_level, p.separation_level)
        kernel.run_reps(np.arange(reps, dtype=np.int64), kp, tab, st, out, rk)
        return st, out

    (s1, o1), (s2, o2) = run(False), run(True)
    for f in ("end_tick", "reason", "events_observed", "all_decided_tick", "n_changes",
              "sum_t_obs", "sum_t_diss", "ts_counts"):
        assert np.array_equal(getattr(o1, f), getattr(o2, f)), f
    assert np.array_equal(s1.opinion, s2.opinion) and np.array_equal(s1.a, s2.a)
    assert np.array_equal(s2.sep_lo, s2.lo) and np.array_equal(s2.sep_hi, s2.hi)


@pytest.mark.parametrize("engine", ["fast", "reference"])
def test_sticky_needs_a_vote(engine):
    """adopt_rule matters only for opinions adopted from a vote: without vote_adopt, and
    with one robot (which never hears a ballot: its own vote alone adopts nothing),
    sticky gives exactly the belief_change tables."""
    no_vote = SCENARIOS["dmmd_easy"] | dict(max_ticks=20_000)
    assert_same_tables(sim(no_vote, engine), sim(no_vote | dict(adopt_rule="sticky"), engine),
                       skip_columns=("adopt_rule",))
    alone = SCENARIOS["one_robot"] | dict(vote_adopt=True, termination="none", max_ticks=40_000)
    assert_same_tables(sim(alone, engine), sim(alone | dict(adopt_rule="sticky"), engine),
                       skip_columns=("adopt_rule",))
    # the lone robot does retract opinions (so a sticky one would show)
    assert sim(alone, engine).timeseries.groupby("rep")["n_undecided"].apply(
        lambda u: (u.diff() > 0).sum()).sum() > 5


# ================================================================ adoption, by hand

AdoptState = namedtuple("AdoptState", ["opinion", "op_src", "cnt", "sep_lo", "sep_hi", "opt_sep_lo", "opt_sep_hi"])
AdoptKp = namedtuple("AdoptKp", ["adopt_rule", "n_areas", "paths_on", "n_options"])
# belief states of a robot's two areas: (lo, hi) per area
SEPARATED_0 = ((10.0, 20.0), (1.0, 5.0))    # area 0's interval above area 1's
SEPARATED_1 = ((1.0, 5.0), (10.0, 20.0))
OVERLAP = ((1.0, 10.0), (5.0, 20.0))
# (event, expected opinion under belief_change, under sticky); the robot starts undecided
SEQUENCE = [
    (("vote", 1), 1, 1),          # adopts the vote's winner
    (("belief", OVERLAP), -1, 1),  # unseparated: dropped / kept (it came from the vote)
    (("belief", OVERLAP), -1, 1),
    (("vote", 0), 0, 0),          # the next vote replaces it
    (("belief", SEPARATED_1), 1, 1),  # own intervals separate: that area, from separation
    (("belief", OVERLAP), -1, -1),    # an opinion from separation is retracted
    (("vote", 1), 1, 1),
    (("belief", SEPARATED_1), 1, 1),  # separation confirms: now from separation
    (("belief", OVERLAP), -1, -1),
    (("vote", 0), 0, 0),
    (("vote", 1), 1, 1),
    (("belief", SEPARATED_0), 0, 0),  # separation overrides a voted opinion
]


@pytest.mark.parametrize("rule", ["belief_change", "sticky"])
def test_adoption_rule_by_hand_engine(rule):
    st = AdoptState(np.full((1, 1), -1, np.int64), np.zeros((1, 1), np.int8),
                    np.array([[0, 0, 1]], np.int64), np.zeros((1, 1, 2)), np.zeros((1, 1, 2)),
                    np.zeros((1, 1, 2)), np.zeros((1, 1, 2)))  # the paths' (paths_on False)
    kp = AdoptKp(codes.ADOPT_RULES[rule], 2, False, 2)
    for (kind, arg), want_bc, want_sticky in SEQUENCE:
        before = int(st.opinion[0, 0])
        if kind == "vote":
            changed = adoption.adopt_vote(st, 0, 0, arg, kp)
        else:
            for k, (lo, hi) in enumerate(arg):
                st.sep_lo[0, 0, k], st.sep_hi[0, 0, k] = lo, hi
            changed = adoption.after_belief_change(st, 0, 0, kp)
        want = want_bc if rule == "belief_change" else want_sticky
        assert st.opinion[0, 0] == want, (kind, arg)
        assert changed == (want != before)
        assert st.cnt[0].sum() == 1 and st.cnt[0, want if want >= 0 else 2] == 1


@pytest.mark.parametrize("rule", ["belief_change", "sticky"])
def test_adoption_rule_by_hand_twin(rule):
    opinion, from_vote = -1, False
    for (kind, arg), want_bc, want_sticky in SEQUENCE:
        if kind == "vote":
            opinion, from_vote = arg, True
        else:
            (lo0, hi0), (lo1, hi1) = arg
            separated = 0 if lo0 > hi1 else 1 if lo1 > hi0 else -1
            opinion, from_vote = ref.opinion_after_belief_change(opinion, from_vote, separated,
                                                                 rule == "sticky")
        assert opinion == (want_bc if rule == "belief_change" else want_sticky), (kind, arg)


# ================================================================ separation level

def _separated(a, b, level):
    """The twin's separation test written once more, with scipy.stats.invgamma."""
    K = len(a)
    lo = [stats.invgamma(a[k], scale=b[k]).ppf((1 - level) / 2) for k in range(K)]
    hi = [stats.invgamma(a[k], scale=b[k]).ppf((1 + level) / 2) for k in range(K)]
    for k in range(K):
        if all(lo[k] > hi[j] for j in range(K) if j != k):
            return k
    return -1


@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("levels", [(0.95, 0.5), (0.95, 0.8), (0.5, 0.95)])
def test_separation_level_changes_the_opinion_only(engine, levels):
    """One robot in permanent warm-up (it always visits the area with the fewest own
    samples, whatever its opinion) and t_diss from the widest interval: its visits, t_obs
    and t_diss depend on ci_level only. separation_level must leave all of them alone,
    change the opinions, and the final opinion is the separation test at that level."""
    ci, sep = levels
    cfg = SCENARIOS["one_robot"] | dict(warmup_samples=10**6, termination="none",
                                        max_ticks=15_000, ci_level=ci)
    base = sim(cfg, engine, reps=8)
    other = sim(cfg | dict(separation_level=sep), engine, reps=8)
    assert (base.runs["separation_level"] == ci).all() and (other.runs["separation_level"] == sep).all()
    for col in ("events_observed", "mean_t_obs", "mean_t_diss", "visits_0", "visits_1"):
        assert base.runs[col].equals(other.runs[col]), col
    pd.testing.assert_frame_equal(base.samples, other.samples)
    for name in ("robots",):
        t1, t2 = getattr(base, name), getattr(other, name)
        for col in ("a_0", "a_1", "b_0", "b_1"):
            assert t1[col].equals(t2[col])
    assert not base.timeseries["n_undecided"].equals(other.timeseries["n_undecided"])
    for res, level in ((base, ci), (other, sep)):
        for _, r in res.robots.iterrows():
            assert r["opinion"] == _separated([r["a_0"], r["a_1"]], [r["b_0"], r["b_1"]], level)


def test_separation_level_follows_ci_level():
    assert make_params().separation_level == 0.95
    assert make_params(ci_level=0.9).separation_level == 0.9
    assert make_params(ci_level=0.9, separation_level=0.5).separation_level == 0.5
    p = make_params(separation_level=0.5)
    assert p.ci_level == 0.95 and p.replace(ci_level=0.8).separation_level == 0.5
    assert make_params().replace(ci_level=0.8).separation_level == 0.8   # equal: still follows
    assert make_params().replace(separation_level=0.7).ci_level == 0.95


# ================================================================ baseline, by hand

def _timer(T: float, n: int) -> float:
    if n > 1:
        return max(1.0, T * (1.0 - 0.01 * n))
    return T * (1.01 if n == 1 else 1.05)


@pytest.mark.parametrize("timer", ["shared", "per_area"])
@pytest.mark.parametrize("rule", ["pooled", "per_area"])
def test_baseline_replayed_from_the_twins_visits(timer, rule):
    """Every visit of the twin's log: t_obs = ceil(T) of the visited area's timer (one
    timer for all areas when shared), T adapted by that visit's events; after each
    visit the events rule (over the last base_window visits to any area, or each
    area's own last base_window visits) and the lowest-rate opinion. The final opinion
    of every robot is the replay's."""
    p = make_params(SCENARIOS["baseline_easy"] | dict(base_timer=timer, base_rule=rule,
                                                      termination="none", max_ticks=12_000))
    K, W = p.n_areas, p.base_window
    checked = decided = 0
    for rep in range(4):
        log = []
        rec = ref.run_rep(p, rep_generator(7, 0, rep), robots=True, visit_log=log)
        for robot in range(p.n_robots):
            T = [p.base_t_obs] * (K if timer == "per_area" else 1)
            last, per_area, visits, op = deque(maxlen=W), [deque(maxlen=W) for _ in range(K)], [0] * K, -1
            for _, k, _, t_obs, n in (v for v in log if v[0] == robot):
                j = k if timer == "per_area" else 0
                assert t_obs == max(1, math.ceil(T[j]))
                T[j] = _timer(T[j], n)
                last.append(n)
                per_area[k].append((n, t_obs))
                visits[k] += 1
                if rule == "pooled":
                    ok = p.base_events_lo <= sum(last) <= p.base_events_hi
                else:
                    ok = all(p.base_events_lo <= sum(v[0] for v in per_area[kk]) <= p.base_events_hi
                             for kk in range(K))
                if ok and min(visits) >= p.base_min_visits:
                    rate = [sum(v[0] for v in per_area[kk]) / sum(v[1] for v in per_area[kk])
                            for kk in range(K)]
                    op = int(np.argmin(rate))
                checked += 1
            assert rec.robots["opinion"][robot] == op
            decided += op >= 0
    assert checked > 1000 and decided > 5


@pytest.mark.parametrize("engine", ["fast", "reference"])
@pytest.mark.parametrize("timer", ["shared", "per_area"])
def test_baseline_timers_without_events(engine, timer):
    """Rates so low that no visit sees an event: every visit lengthens its timer by 5%.
    Shared: the m-th visit lasts ceil(T0 1.05^m) whatever the area; per area: the j-th
    visit to an area lasts ceil(T0 1.05^j). mean_t_obs is then fixed by the completed
    visits per area (and which area, if any, the robot is measuring at the end)."""
    cfg = SCENARIOS["baseline_easy"] | dict(n_robots=1, rates=[1e-13, 2e-13], base_t_obs=7.0,
                                            base_timer=timer, termination="none", max_ticks=9_000)
    res = gs.simulate(cfg, reps=10, seed=4, engine=engine, robots=True)
    assert (res.runs["events_observed"] == 0).all()

    def durations(n):
        T, out = 7.0, []
        for _ in range(n):
            out.append(max(1, math.ceil(T)))
            T *= 1.05
        return out

    for _, r in res.runs.iterrows():
        v = [int(r["visits_0"]), int(r["visits_1"])]
        assert min(v) >= 3
        cands = []
        for extra in (None, 0, 1):              # a visit in progress at the end, if any
            w = list(v)
            if extra is not None:
                w[extra] += 1
            if timer == "shared":
                d = durations(sum(w))
            else:
                d = durations(w[0]) + durations(w[1])
            cands.append(sum(d) / len(d))
        assert any(r["mean_t_obs"] == pytest.approx(c, rel=1e-12) for c in cands), (r["mean_t_obs"], cands)


# ================================================================ bad values

_register_subcommands()


@pytest.mark.parametrize("setting, message", [
    ("adopt_rule=forever", "adopt_rule must be one of belief_change, sticky"),
    ("base_timer=each", "base_timer must be one of shared, per_area"),
    ("base_rule=3", "base_rule must be a string"),
    ("separation_level=1", "separation_level must be < 1"),
    ("separation_level=0", "separation_level must be > 0"),
    ("separation_level=abc", "separation_level must be a number"),
])
def test_bad_values_are_one_line_exit_2(setting, message, tmp_path):
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["run", "--set", setting, "--out", str(out)])
    assert r.exit_code == 2
    lines = [line for line in r.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0], r.output
    assert not out.exists()
    with pytest.raises(ConfigError, match=message.split(" must")[0]):
        key, _, value = setting.partition("=")
        make_params({key: gs.params.parse_value(value)})
