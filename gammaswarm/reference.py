"""The reference twin: a slow, plainly written, tick-by-tick implementation of the model.

It follows ``docs/model.md`` literally: a loop over ticks ``0 .. max_ticks-1`` that walks
the six steps of "Order within a tick" (Nesting ends, Measuring ends, Leaving ends,
Returning ends, hazard events, termination check), with robots going by index inside
each step. It shares no model code with the compiled engine (``gammaswarm/engine/``);
it uses only ``params``, ``result`` and ``seeding``. The fast engine is tested
statistically against it.

A repetition's state is one :class:`RefState`; each transition is a function of it
(``leave_nest``, ``end_visit``, ``enter_area``, ``enter_nest``, as the engine's
``dmmd.py`` and ``baseline.py`` have them), each step of a tick another (``transitions``,
``hazards``, ``terminated``), and :func:`run_rep` only walks the ticks.

Hazard events: :class:`World` walks every area's event times tick by tick, watched or
not, each area from its own NumPy Generator seeded from (seed, rep, area): exponential
or Weibull gaps, a redraw from the change tick at each ``rate_changes`` row.
:class:`Senses` thins what a measuring robot perceives (``detect_prob``) and adds its
false alarms (``false_alarm_rate``), from the repetition's sensing Generator.

Bookkeeping conventions (docs/model.md leaves these open):

* events (``events_observed``, ``samples_<k>``, a robot's ``events``, the samples table)
  are booked when they happen (step 5), so a visit cut off by the end of the run still
  counts what it saw; the visit itself (``visits``) and the belief update are booked when
  Measuring ends (step 2); ``t_obs`` is counted on entering Measuring;
* a "sample" is one observed event with its interarrival time ``x`` (from arrival for
  the first event of a visit, from the previous event otherwise) for every algorithm
  and estimator; under ``exposure`` and ``baseline`` the belief does not use ``x`` but
  the samples table still lists them, and ``samples_<k>`` = events observed in area k.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.special import gammaincinv

from .algorithms import get_algorithm
from .params import Params
from .result import REASON_CODE, RepRecord
from .seeding import (BREAKDOWNS, DAMAGE, feedback_generator, rep_generator, risk_generator,
                      sense_generator, world_generators)

__all__ = ["run_batch", "run_rep", "RefState", "credible_interval", "matched_gamma",
           "matched_interval", "opinion_from_belief",
           "opinion_after_belief_change", "majority_vote", "visit_samples", "AreaBelief",
           "confidence_share", "info_gain_target", "wrong_probability", "skips_visit",
           "breakdown_ticks", "CONTROLLERS", "IMPLEMENTS", "REFUSES"]

# The twin follows the algorithm registry (gammaswarm/algorithms.py) like the engine: an
# algorithm is a controller, a sharing flag and parameter defaults (already in Params).
CONTROLLERS = ("baseline", "dmmd")
#: the parameters the twin implements, and those it refuses (none); a new parameter goes
#: in one of them (tests/test_implementations.py)
IMPLEMENTS = frozenset({
    "algorithm", "rates", "n_robots", "hazard", "weibull_shape", "rate_changes", "detect_prob",
    "false_alarm_rate", "forget", "init_wait_max", "travel_ticks", "prior_a", "prior_b", "estimator",
    "ci_window", "ci_level", "separation_level", "c_diss", "diss_offset", "t_diss_max", "time_scale",
    "diss_width", "message_loss", "warmup_samples", "vote_adopt", "adopt_rule", "obs_factor",
    "share_weight", "damage_prob", "failure_rate", "share_rule", "target_rule", "skip_margin",
    "base_t_obs", "base_timer", "base_balance", "base_min_visits", "base_window", "base_events_lo",
    "base_events_hi", "base_rule", "termination", "max_ticks", "record_every",
    "explore_visits", "feedback_prob", "feedback_delay", "cue_rates", "cue_weights", "paths",
})
REFUSES: frozenset = frozenset()
NESTING, LEAVING, MEASURING, RETURNING, LOST = 0, 1, 2, 3, 4
UNDECIDED = -1

# ---------------------------------------------------------------------------------
# credible intervals (scipy, exact), cached by (probability, a)

_Q_CACHE: dict = {}


def _gammaincinv(a: float, p: float) -> float:
    key = (p, a)
    q = _Q_CACHE.get(key)
    if q is None:
        if len(_Q_CACHE) > 200_000:
            _Q_CACHE.clear()
        q = float(gammaincinv(a, p))
        _Q_CACHE[key] = q
    return q


def credible_interval(a: float, b: float, level: float) -> tuple[float, float]:
    """Equal-tailed interval of InvGamma(shape a, scale b) at ``level``:
    ``lo = b / gammaincinv(a, (1+level)/2)``, ``hi = b / gammaincinv(a, (1-level)/2)``."""
    lo = b / _gammaincinv(a, (1.0 + level) / 2.0)
    hi = b / _gammaincinv(a, (1.0 - level) / 2.0)
    return lo, hi


def matched_gamma(a: list, b: list, weights: list) -> tuple[float, float]:
    """(shape, rate) of the Gamma with the mean and variance of h = sum_j w_j lambda_j,
    lambda_j ~ Gamma(a_j, rate b_j) (docs/model.md, "Composite options"):
    m = sum w a/b, v = sum w^2 a/b^2, shape m^2/v, rate m/v."""
    x = [w * (aj / bj) for w, aj, bj in zip(weights, a, b)]   # each term's mean
    top = max(x)
    y = [xj / top for xj in x]         # scaled: m^2 may overflow where shape and rate do not
    s = sum(y)
    shape = s * s / sum(yj * yj / aj for yj, aj in zip(y, a))
    return shape, shape / (top * s)


def matched_interval(a: list, b: list, weights: list, level: float) -> tuple[float, float]:
    """The credible interval of 1/h, h ~ the matched Gamma (matched_gamma): 1/h is
    InvGamma(shape m^2/v, scale m/v)."""
    shape, rate = matched_gamma(a, b, weights)
    return credible_interval(shape, rate, level)


def path_intervals(a: list, b: list, options: tuple, level: float) -> tuple[list, list]:
    """Each option's interval (docs/model.md, "Paths"): a one-segment path's is its
    segment's own; a longer path's the moment-matched one over its segments, weights 1."""
    los, his = [], []
    for path in options:
        if len(path) == 1:
            lo, hi = credible_interval(a[path[0]], b[path[0]], level)
        else:
            lo, hi = matched_interval([a[k] for k in path], [b[k] for k in path], [1.0] * len(path),
                                      level)
        los.append(lo)
        his.append(hi)
    return los, his


def path_opinion(a: list, b: list, options: tuple, level: float) -> int:
    """The path whose interval's lower end exceeds every other path's upper end, or
    UNDECIDED."""
    los, his = path_intervals(a, b, options, level)
    P = len(options)
    for p in range(P):
        if all(los[p] > his[q] for q in range(P) if q != p):
            return p
    return UNDECIDED


def opinion_from_belief(a: list, b: list, level: float) -> int:
    """The area with the highest mode D = b/(a+1) among the areas whose ``lo`` exceeds
    the ``hi`` of every other area; UNDECIDED (-1) when there is none. (At most one area
    can be separated from all others, so "highest mode" only matters formally; ties go
    to the lowest index.)"""
    K = len(a)
    los, his = [], []
    for k in range(K):
        lo, hi = credible_interval(a[k], b[k], level)
        los.append(lo)
        his.append(hi)
    best = UNDECIDED
    best_mode = -math.inf
    for k in range(K):
        separated = True
        for j in range(K):
            if j != k and not (los[k] > his[j]):
                separated = False
                break
        if separated:
            mode = b[k] / (a[k] + 1.0)
            if mode > best_mode:
                best, best_mode = k, mode
    return best


def opinion_after_belief_change(current: int, from_vote: bool, separated: int,
                                sticky: bool) -> tuple[int, bool]:
    """A robot's (opinion, from_vote) after a belief change whose intervals give
    ``separated`` (the separated area, or UNDECIDED). ``adopt_rule = "belief_change"``:
    the separation test decides. ``"sticky"``: the same, except that an opinion adopted
    from a vote (``from_vote``) is kept while the intervals do not separate."""
    if sticky and from_vote and separated == UNDECIDED:
        return current, True
    return separated, False


def majority_vote(own: int, ballots: list, K: int, choice) -> int:
    """Majority over the robot's own decided opinion (``own >= 0``) and the decided
    ballots; ties, and no ballots at all, go to ``choice`` (uniform) over the tied (or
    all) areas."""
    tally = [0] * K
    if own >= 0:
        tally[own] += 1
    for o in ballots:
        tally[o] += 1
    top = max(tally)
    return choice([k for k in range(K) if tally[k] == top])


# ---------------------------------------------------------------------------------
# the rules of "Robots at risk" (docs/model.md), written out plainly


def confidence_share(a: float, b: float, senders: list, prior_a: float, weight: float):
    """share_rule = confidence, one area: the arriving robot's (a, b) and the senders'
    [(a_j, b_j), ...]. Each sender weighs c_j = a_j - prior_a; the robot moves towards
    the weighted means by weight * min(1, mean c_j / (a - prior_a)). Returns (a, b,
    changed); unchanged when no sender has any evidence."""
    conf = [aj - prior_a for aj, _ in senders]
    total = sum(conf)
    if not total > 0.0:
        return a, b, False
    a_bar = sum(c * aj for c, (aj, _) in zip(conf, senders)) / total
    b_bar = sum(c * bj for c, (_, bj) in zip(conf, senders)) / total
    mean_conf = total / len(senders)
    own = a - prior_a
    lam = weight if own <= mean_conf else weight * mean_conf / own
    return (1.0 - lam) * a + lam * a_bar, (1.0 - lam) * b + lam * b_bar, True


def wrong_probability(a: list, b: list) -> float:
    """Approximate probability that the area with the largest ln(b/a) is not the safest:
    ln(theta_k) ~ Normal(ln(b_k/a_k), 1/a_k), summed over the other areas (union bound)."""
    mu = [math.log(bk / ak) for ak, bk in zip(a, b)]
    lead = max(range(len(a)), key=lambda k: (mu[k], -k))   # ties: the lowest index
    total = 0.0
    for j in range(len(a)):
        if j != lead:
            z = (mu[lead] - mu[j]) / math.sqrt(1.0 / a[lead] + 1.0 / a[j])
            total += 0.5 * math.erfc(z / math.sqrt(2.0))
    return total


def info_gain_target(a: list, b: list, hi: list, obs_factor: float, choice) -> int:
    """target_rule = info_gain: the area whose planned visit (t_obs = max(1, ceil(obs_factor
    hi_k)), bringing t_obs a_k / b_k events on average, lowers wrong_probability most
    (a_k -> a_k + that, ln(b_k/a_k) kept); exact ties go to ``choice`` (uniform)."""
    now = wrong_probability(a, b)
    gains = []
    for k in range(len(a)):
        t_obs = max(1, math.ceil(obs_factor * hi[k]))
        after = list(a)
        after[k] = a[k] + t_obs * a[k] / b[k]
        b_after = list(b)
        b_after[k] = b[k] * after[k] / a[k]   # keeps ln(b_k/a_k)
        gains.append(now - wrong_probability(after, b_after))
    top = max(gains)
    return choice([k for k in range(len(a)) if gains[k] == top])


def skips_visit(opinion: int, lo: list, hi: list, margin: float) -> bool:
    """skip_margin: a decided robot skips when lo of its opinion exceeds the highest hi of
    the other areas by more than margin times the wider of those two intervals."""
    if opinion < 0 or margin <= 0:
        return False
    j = max((k for k in range(len(lo)) if k != opinion), key=lambda k: (hi[k], -k))
    gap = lo[opinion] - hi[j]
    return gap > margin * max(hi[opinion] - lo[opinion], hi[j] - lo[j])


def breakdown_ticks(rng: np.random.Generator, n: int, rate: float) -> list:
    """failure_rate: each robot's breakdown tick; a robot breaks down in a tick with
    probability 1 - exp(-rate), independently (the first such tick: a geometric number)."""
    if rate <= 0:
        return [None] * n
    q = -math.expm1(-rate)
    return [int(t) - 1 for t in rng.geometric(q, size=n)]


def visit_samples(start: int, events: list) -> list:
    """Interarrival samples of one visit that began at tick ``start``.

    ``events`` is a list of ``(tick, count)`` in tick order (count >= 1). Returns a list
    of ``(x, tick, from_arrival)``: the first event gives ``x = tick - start`` and
    ``from_arrival = True``; each later one ``x = tick - previous event tick`` (0 for
    several events in one tick). The time after the last event is discarded."""
    out = []
    prev = start
    first = True
    for e, c in events:
        for _ in range(c):
            out.append((e - prev, e, first))
            first = False
            prev = e
    return out


class AreaBelief:
    """One robot's belief (a, b) about one area, with the ring buffer of its own last
    ``window`` samples (interarrival: x; exposure: (n, t_obs) per visit)."""

    __slots__ = ("a", "b", "prior_a", "prior_b", "window", "buf", "forget")

    def __init__(self, prior_a: float, prior_b: float, window: int, forget: float = 0.0):
        self.forget = float(forget)
        self.a = float(prior_a)
        self.b = float(prior_b)
        self.prior_a = float(prior_a)
        self.prior_b = float(prior_b)
        self.window = int(window)
        self.buf = deque()

    def decay(self) -> None:
        """``forget`` (extension): before a new sample the belief moves back towards the
        prior, a <- prior_a + (1 - forget)(a - prior_a), b likewise."""
        if self.forget > 0.0:
            self.a = self.prior_a + (1.0 - self.forget) * (self.a - self.prior_a)
            self.b = self.prior_b + (1.0 - self.forget) * (self.b - self.prior_b)

    def add_interarrival(self, x: float) -> None:
        """a += 1, b += x; then, if the buffer was full, the oldest sample leaves:
        a = max(a - 1, prior_a), b = max(b - x_old, prior_b)."""
        self.decay()
        self.a += 1.0
        self.b += x
        if self.window > 0:
            self.buf.append(x)
            if len(self.buf) > self.window:
                old = self.buf.popleft()
                self.a = max(self.a - 1.0, self.prior_a)
                self.b = max(self.b - old, self.prior_b)

    def add_exposure(self, n: int, t_obs: int) -> None:
        """a += n, b += t_obs; then, if the buffer was full, the oldest visit leaves:
        a = max(a - n_old, prior_a), b = max(b - t_obs_old, prior_b)."""
        self.decay()
        self.a += n
        self.b += t_obs
        if self.window > 0:
            self.buf.append((n, t_obs))
            if len(self.buf) > self.window:
                n_old, t_old = self.buf.popleft()
                self.a = max(self.a - n_old, self.prior_a)
                self.b = max(self.b - t_old, self.prior_b)


# ---------------------------------------------------------------------------------
# randomness: everything of a repetition comes from its one numpy Generator, except
# breakdowns and damage, which draw from the repetition's risk stream (seeding.py)


class _Randoms:
    """Block-drawn uniforms from one Generator (the robots' decisions)."""

    UNIFORM_BLOCK = 1024

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self._u: list = []
        self._ui = 0

    def uniform(self) -> float:
        if self._ui >= len(self._u):
            self._u = self.rng.random(self.UNIFORM_BLOCK).tolist()
            self._ui = 0
        u = self._u[self._ui]
        self._ui += 1
        return u

    def index(self, n: int) -> int:
        """Uniform integer in [0, n)."""
        return min(n - 1, int(self.uniform() * n))

    def choice(self, options: list):
        """Uniform choice; no draw when there is only one option."""
        if len(options) == 1:
            return options[0]
        return options[self.index(len(options))]


class World:
    """The hazard world: for each area, the real times of its events, from tick 0.

    Area k's next event is at real time ``nxt[k]``; it belongs to tick floor(nxt[k]).
    Gaps are Exponential(mean 1/rate) or Weibull(shape beta, scale 1/(rate Gamma(1+1/beta))).
    At a change tick c the rates become the row's and every area's next event is drawn
    afresh as c + gap (the renewal restarts at c)."""

    def __init__(self, p: Params, gens: list):
        self.gens = gens
        self.weibull = p.hazard == "weibull"
        self.beta = p.weibull_shape
        # with cues (cue_rates), one process per (area k, cue c), at k * n_cues + c
        self.rates = [x for row in p.cue_rates for x in row] if p.cues and p.cue_rates else list(p.rates)
        self.changes = {row[0]: list(row[1:]) for row in p.rate_changes}
        self.nxt = [self.gap(k) for k in range(len(gens))]

    def gap(self, k: int) -> float:
        rate = self.rates[k]
        if self.weibull:
            scale = 1.0 / (rate * math.gamma(1.0 + 1.0 / self.beta))
            return scale * float(self.gens[k].weibull(self.beta))
        return float(self.gens[k].exponential(1.0 / rate))

    def events(self, t: int) -> list:
        """Number of events of tick ``t`` in each area (with cues: each (area, cue), in the
        order k * n_cues + c). Call for t = 0, 1, 2, ... in order."""
        if t in self.changes:
            self.rates = self.changes[t]
            self.nxt = [t + self.gap(k) for k in range(len(self.gens))]
        counts = []
        for k in range(len(self.gens)):
            c = 0
            while self.nxt[k] < t + 1:
                c += 1
                self.nxt[k] += self.gap(k)
            counts.append(c)
        return counts


class Senses:
    """What a measuring robot perceives: each real event with probability ``detect_prob``,
    plus Poisson(``false_alarm_rate``) spurious events in every tick it measures (after
    the tick's real events: a robot destroyed by one of them perceives no false alarm)."""

    FA_BLOCK = 4096

    def __init__(self, p: Params, rng: np.random.Generator):
        self.rng = rng
        self.p_detect = p.detect_prob
        self.fa_rate = p.false_alarm_rate
        self._fa: list = []

    def false_alarms(self) -> int:
        """Poisson(false_alarm_rate) spurious events of one robot in one tick (drawn in
        blocks; every call still gets its own independent count)."""
        if not self._fa:
            self._fa = self.rng.poisson(self.fa_rate, self.FA_BLOCK).tolist()
        return self._fa.pop()

    def detected(self, real: int) -> int:
        """How many of ``real`` real events one measuring robot notices."""
        if self.p_detect < 1.0 and real:
            return int(self.rng.binomial(real, self.p_detect))
        return real


# ---------------------------------------------------------------------------------
# the robot


class Robot:
    __slots__ = ("idx", "state", "start", "end", "target", "t_obs", "opinion", "bcast", "heard",
                 "belief", "events", "visits", "visit_events", "T", "last_visits", "area_visits",
                 "from_vote", "lost", "explore_start", "known", "fb_lost", "pending", "cue_events",
                 "path", "seg_pos", "path_n", "opt_visits")

    def __init__(self, idx: int, K: int, p: Params, first_stay: int, baseline: bool):
        self.idx = idx
        self.state = NESTING
        self.start = 0
        self.end = first_stay
        self.target = -1
        self.t_obs = 0
        self.opinion = UNDECIDED
        self.from_vote = False          # the opinion was adopted from a vote (adopt_rule)
        self.bcast = UNDECIDED          # opinion broadcast during the current stay
        self.heard = {}                 # robot id -> latest opinion heard this stay
        self.events = [0] * K           # own events (= samples) per area, whole run
        self.visits = [0] * K           # own completed visits per area
        self.visit_events = []          # (tick, count) seen during the current visit
        self.cue_events = [[] for _ in range(p.n_cues)]  # with cues: the same, per cue
        self.lost = -1                  # tick it was destroyed, -1 while it lives
        self.explore_start = None       # s_i of explore_visits, drawn at its first departure
        self.known = [0] * K            # samples of the measurements applied (warm-up, skip)
        self.fb_lost = False            # feedback_prob: this visit's measurement is lost
        self.pending = deque()          # feedback_delay: (due, area, xs, n, t_obs) per visit
        O = p.n_options                 # paths: the options are the paths
        self.path = -1                  # the option (path) being visited
        self.seg_pos = 0                # position on it of the segment target
        self.path_n = 0                 # events of this path visit so far (baseline)
        self.opt_visits = [0] * O       # own completed visits per option
        if baseline:
            self.belief = None
            # observation timer: one for all options (base_timer shared), or one per option
            self.T = [float(p.base_t_obs)] * (O if p.base_timer == "per_area" else 1)
            self.last_visits = deque(maxlen=p.base_window)          # n of last visits, any option
            self.area_visits = [deque(maxlen=p.base_window) for _ in range(O)]  # (n, t_obs)
        else:
            # one belief per area, or with cues per (area k, cue c), at k * n_cues + c
            units = K * p.n_cues if p.cues else K
            self.belief = [AreaBelief(p.prior_a, p.prior_b, p.ci_window, p.forget) for _ in range(units)]
            self.T = None
            self.last_visits = None
            self.area_visits = None

    def ab(self):
        return [bl.a for bl in self.belief], [bl.b for bl in self.belief]


# ---------------------------------------------------------------------------------
# one repetition: its state (RefState) and one function per transition, as the engine's
# dmmd.py and baseline.py have them


@dataclass(eq=False)
class RefState:
    """Everything one repetition of the twin holds: the settings read from Params, the
    random sources, the robots and their schedule, the run totals and the records."""

    p: Params
    baseline: bool
    sharing: bool
    rnd: _Randoms
    world: World
    senses: Senses
    bots: list
    damage_rng: np.random.Generator | None
    fb_rng: np.random.Generator | None = None       # feedback_prob's draws
    samples: bool = False
    events: bool = False
    visit_log: list | None = None
    nest_log: dict | None = None
    breakdowns: dict = field(default_factory=dict)   # tick -> robots that break down then
    schedule: dict = field(default_factory=dict)     # tick -> robots whose state ends then
    nesting: set = field(default_factory=set)        # ids of robots Nesting now
    changed: bool = False     # an opinion changed, or a robot was lost, this tick
    tot_events: int = 0
    tot_exposed: int = 0
    sum_t_obs: float = 0.0
    n_t_obs: int = 0
    sum_t_diss: float = 0.0
    n_t_diss: int = 0
    all_decided_tick: int = -1
    n_lost: int = 0
    first_loss: int = -1
    skipped: int = 0
    fb_lost: int = 0          # measurements lost (feedback_prob)
    end_tick: int = 0
    reason: int = 0
    s_robot: list = field(default_factory=list)   # the samples table
    s_area: list = field(default_factory=list)
    s_tick: list = field(default_factory=list)
    s_x: list = field(default_factory=list)
    s_fa: list = field(default_factory=list)
    s_cue: list = field(default_factory=list)     # with cues: each sample's cue
    e_cue: list = field(default_factory=list)     # with cues: each event's cue
    e_tick: list = field(default_factory=list)    # the events table
    e_area: list = field(default_factory=list)
    e_watch: list = field(default_factory=list)
    ts_tick: list = field(default_factory=list)   # the time series
    ts_counts: list = field(default_factory=list)
    ts_events: list = field(default_factory=list)
    ts_lost: list = field(default_factory=list)

    @property
    def K(self) -> int:
        return self.p.n_areas

    @property
    def O(self) -> int:
        """Options: the areas, or the paths."""
        return self.p.n_options

    @property
    def N(self) -> int:
        return self.p.n_robots


def new_state(p: Params, rng: np.random.Generator, world: World | None, senses: Senses | None,
              risk: tuple | None, feedback: np.random.Generator | None = None,
              **records) -> RefState:
    """Tick 0: every robot nests, undecided, for a uniform first stay; breakdown ticks
    drawn from the risk stream."""
    alg = get_algorithm(p.algorithm)
    if alg.controller not in CONTROLLERS:
        raise NotImplementedError(f"the reference twin implements the controllers "
                                  f"{', '.join(CONTROLLERS)}; not {alg.controller!r}")
    K, N = p.n_areas, p.n_robots
    baseline = alg.controller == "baseline"
    rnd = _Randoms(rng)
    world = world if world is not None else World(p, [rng] * K)
    senses = senses if senses is not None else Senses(p, rng)
    first = rng.integers(1, p.init_wait_max + 1, size=N).tolist()
    bots = [Robot(i, K, p, int(first[i]), baseline) for i in range(N)]
    if (p.failure_rate > 0 or p.damage_prob > 0) and risk is None:
        raise ValueError("failure_rate and damage_prob need the risk stream (risk=...)")
    s = RefState(p=p, baseline=baseline, sharing=alg.sharing, rnd=rnd, world=world,
                 senses=senses, bots=bots, damage_rng=risk[1] if p.damage_prob > 0 else None,
                 fb_rng=feedback if feedback is not None else rng,
                 end_tick=p.max_ticks, reason=REASON_CODE["timeout"], **records)
    for i, tb in enumerate(breakdown_ticks(risk[0], N, p.failure_rate) if p.failure_rate > 0 else []):
        if tb < p.max_ticks:
            s.breakdowns.setdefault(tb, []).append(bots[i])
    for r in bots:
        s.schedule.setdefault(r.end, []).append(r)
    if s.nest_log is not None:
        s.nest_log["stays"] = [(r.idx, 0, r.end, UNDECIDED) for r in bots] if not baseline else []
        s.nest_log["votes"] = []
    s.nesting = set(range(N))
    return s


def counts_now(s: RefState) -> list:
    """Robots per opinion (last: undecided), survivors only."""
    c = [0] * (s.O + 1)
    for r in s.bots:
        if r.lost < 0:
            c[r.opinion if r.opinion >= 0 else s.O] += 1
    return c


def destroy(s: RefState, r: Robot, t: int) -> None:
    """A robot is destroyed: it leaves the nest and its area, its timer is dropped."""
    s.nesting.discard(r.idx)
    r.state = LOST
    r.lost = t
    s.n_lost += 1
    if s.first_loss < 0:
        s.first_loss = t
    s.changed = True


def set_opinion(s: RefState, r: Robot, op: int) -> None:
    if op != r.opinion:
        r.opinion = op
        s.changed = True


def recompute_opinion(s: RefState, r: Robot) -> None:
    """After a belief change: the separation test decides, except that under
    adopt_rule = sticky an opinion adopted from a vote is kept while the intervals
    do not separate."""
    if s.p.cues:
        los, his = intervals(s, r, s.p.separation_level)
        separated = opinion_from_intervals(los, his)
    elif s.p.paths:
        a, b = r.ab()
        separated = path_opinion(a, b, s.p.paths, s.p.separation_level)
    else:
        a, b = r.ab()
        separated = opinion_from_belief(a, b, s.p.separation_level)
    op, r.from_vote = opinion_after_belief_change(
        r.opinion, r.from_vote, separated, s.p.adopt_rule == "sticky")
    set_opinion(s, r, op)


def put(s: RefState, r: Robot, state: int, t: int, duration: int) -> None:
    r.state = state
    r.start = t
    r.end = t + duration
    s.schedule.setdefault(r.end, []).append(r)


def intervals(s: RefState, r: Robot, level: float | None = None, weights: list | None = None) -> tuple[list, list]:
    """Every area's interval at ``level`` (default ci_level); with cues, the moment-matched
    interval of its cues' beliefs with ``weights`` (default cue_weights)."""
    level = s.p.ci_level if level is None else level
    los, his = [], []
    if s.p.cues:
        C = s.p.n_cues
        w = (list(s.p.cue_weights) or [1.0] * C) if weights is None else weights
        for k in range(s.K):
            cue = r.belief[k * C:(k + 1) * C]
            lo, hi = matched_interval([bl.a for bl in cue], [bl.b for bl in cue], w, level)
            los.append(lo)
            his.append(hi)
        return los, his
    for bl in r.belief:
        lo, hi = credible_interval(bl.a, bl.b, level)
        los.append(lo)
        his.append(hi)
    return los, his


def opinion_from_intervals(los: list, his: list) -> int:
    """The area whose lo exceeds every other area's hi; UNDECIDED if none."""
    K = len(los)
    for k in range(K):
        if all(los[k] > his[j] for j in range(K) if j != k):
            return k
    return UNDECIDED


def dissemination_time(s: RefState, r: Robot) -> int:
    p = s.p
    if p.paths:  # the paths' intervals
        los, his = path_intervals(*r.ab(), p.paths, p.ci_level)
    else:
        los, his = intervals(s, r)
    widths = [hi - lo for lo, hi in zip(los, his)]
    if p.diss_width == "opinion" and r.opinion >= 0:
        width = widths[r.opinion]
    else:
        width = max(widths)
    w = width / p.time_scale
    return max(1, math.ceil(min(p.c_diss / (w + p.diss_offset), p.t_diss_max)))


# --- step 1: Nesting ends -> Leaving (choose the target; vote) -----------------------

def leave_nest(s: RefState, r: Robot, t: int) -> None:
    p = s.p
    explore = exploring(s, r)
    if not explore and not s.baseline and p.skip_margin > 0 and min(r.known) >= p.warmup_samples:
        los, his = intervals(s, r)
        if skips_visit(r.opinion, los, his, p.skip_margin):
            # the same stay goes on (heard, start and broadcast kept)
            s.skipped += 1
            r.end = t + dissemination_time(s, r)
            s.schedule.setdefault(r.end, []).append(r)
            return
    s.nesting.discard(r.idx)
    if s.nest_log is not None and not s.baseline:
        s.nest_log["votes"].append((r.idx, r.start, t, dict(r.heard)))
    if explore:
        r.target = explore_target(s, r)
    else:
        r.target = baseline_target(s, r) if s.baseline else dmmd_target(s, r)
    if p.paths:  # the path chosen; its first segment is the target
        r.path, r.seg_pos, r.path_n = r.target, 0, 0
        r.target = p.paths[r.path][0]
    r.heard = {}
    put(s, r, LEAVING, t, p.travel_ticks)


def exploring(s: RefState, r: Robot) -> bool:
    """explore_visits: a DMMD robot explores until it has completed explore_visits x K
    visits; meanwhile it takes no vote (no ballot, adoption, skip or target_rule)."""
    return not s.baseline and sum(r.visits) < s.p.explore_visits * s.K


def explore_target(s: RefState, r: Robot) -> int:
    """The visit after j completed visits goes to (s_i + j) mod K; s_i is uniform, drawn
    when the robot first leaves the nest."""
    if r.explore_start is None:
        r.explore_start = s.rnd.index(s.K)
    return (r.explore_start + sum(r.visits)) % s.K


def baseline_target(s: RefState, r: Robot) -> int:
    """Uniform, unless the robot's visit counts differ by more than base_balance: then
    uniform over its least-visited areas."""
    K = s.O
    visits = r.opt_visits if s.p.paths else r.visits
    lo_v, hi_v = min(visits), max(visits)
    if hi_v - lo_v > s.p.base_balance:
        return s.rnd.choice([k for k in range(K) if visits[k] == lo_v])
    return s.rnd.index(K)


def dmmd_target(s: RefState, r: Robot) -> int:
    """Warm-up (the least-sampled areas), else the vote over the heard ballots (with
    message_loss, vote_adopt and target_rule)."""
    p, K, rnd = s.p, s.O, s.rnd
    fewest = min(r.known)
    if fewest < p.warmup_samples:
        if p.paths:  # the paths whose least-sampled segment has the fewest samples
            least = [min(r.known[k] for k in path) for path in p.paths]
            return rnd.choice([j for j in range(K) if least[j] == min(least)])
        return rnd.choice([k for k in range(K) if r.known[k] == fewest])
    ballots = [r.heard[j] for j in sorted(r.heard) if r.heard[j] >= 0]
    if p.message_loss > 0.0:
        ballots = [o for o in ballots if rnd.uniform() >= p.message_loss]
    tally = [ballots.count(k) + (r.opinion == k) for k in range(K)]
    gain = None   # target_rule = info_gain: an undecided robot or a tied vote
    if p.target_rule == "info_gain" and (r.opinion < 0 or tally.count(max(tally)) > 1):
        a, b = r.ab()
        gain = info_gain_target(a, b, intervals(s, r)[1], p.obs_factor, rnd.choice)
    target = majority_vote(r.opinion, ballots, K, rnd.choice)
    if p.vote_adopt and ballots:
        set_opinion(s, r, target)     # the vote's winner, whatever the target
        r.from_vote = True
    return gain if gain is not None else target


# --- step 2: Measuring ends -> Returning (belief update, opinion) ---------------------

def end_visit(s: RefState, r: Robot, t: int) -> None:
    """The visit counts; its measurement is lost (feedback_prob), queued until
    t + feedback_delay, or (delay 0) applied now."""
    k = r.target
    if s.p.cues:
        cue_end_visit(s, r, t)
        return
    smp = visit_samples(r.start, r.visit_events)
    r.visits[k] += 1
    if s.visit_log is not None:
        s.visit_log.append((r.idx, k, r.start, r.t_obs, len(smp)))
    xs = [float(x) for x, _, _ in smp]
    if s.p.paths and s.baseline:
        r.path_n += len(smp)          # the path's events; its visit is booked at its end
        r.known[k] += len(smp)
    elif r.fb_lost:
        s.fb_lost += 1
    elif s.p.feedback_delay > 0:
        r.pending.append((t + s.p.feedback_delay, k, xs, len(smp), r.t_obs))
    else:
        apply_measurement(s, r, k, xs, len(smp), r.t_obs)
    r.visit_events = []
    if s.p.paths:
        path = s.p.paths[r.path]
        if r.seg_pos + 1 < len(path):  # on to the next segment
            r.seg_pos += 1
            r.target = path[r.seg_pos]
            put(s, r, LEAVING, t, s.p.travel_ticks)
            return
        r.opt_visits[r.path] += 1
        if s.baseline:  # the path's events over its segments, in t_obs ticks of each
            baseline_update(s, r, r.path, r.path_n, r.t_obs)
    put(s, r, RETURNING, t, s.p.travel_ticks)


def cue_end_visit(s: RefState, r: Robot, t: int) -> None:
    """With cues (feedback is refused then): the visit counts, and each cue's samples
    (from arrival to the cue's first event, then its gaps) enter that cue's belief
    (exposure: (n_c, t_obs) per cue); the baseline gets the events of every cue and their
    weighted sum sum_c w_c n_c."""
    p, k, C = s.p, r.target, s.p.n_cues
    per_cue = [visit_samples(r.start, ev) for ev in r.cue_events]
    n = sum(len(smp) for smp in per_cue)
    r.visits[k] += 1
    if s.visit_log is not None:
        s.visit_log.append((r.idx, k, r.start, r.t_obs, n))
    r.known[k] += n
    if s.baseline:
        w = list(p.cue_weights) or [1.0] * C
        baseline_update(s, r, k, n, r.t_obs, math.fsum(wc * len(smp) for wc, smp in zip(w, per_cue)))
    else:
        changed = False
        for c, smp in enumerate(per_cue):
            bl = r.belief[k * C + c]
            if p.estimator == "interarrival":
                for x, _, _ in smp:
                    bl.add_interarrival(float(x))
                changed |= bool(smp)
            else:
                bl.add_exposure(len(smp), r.t_obs)
                changed = True
        if changed:
            recompute_opinion(s, r)
    r.visit_events = []
    r.cue_events = [[] for _ in range(C)]
    put(s, r, RETURNING, t, p.travel_ticks)


def apply_measurement(s: RefState, r: Robot, k: int, xs: list, n: int, t_obs: int) -> None:
    """A visit's measurement reaches the robot: n samples of area k (interarrival
    samples xs) in t_obs ticks."""
    r.known[k] += n
    if s.baseline:
        baseline_update(s, r, k, n, t_obs)
    else:
        dmmd_update(s, r, k, xs, t_obs)


def deliver_due(s: RefState, r: Robot, t: int) -> None:
    """feedback_delay: at a state transition at tick t, before its own logic, the
    measurements due by t, in the order of their visits, each a belief change."""
    while r.pending and r.pending[0][0] <= t:
        _, k, xs, n, t_obs = r.pending.popleft()
        apply_measurement(s, r, k, xs, n, t_obs)


def baseline_update(s: RefState, r: Robot, k: int, n: int, t_obs: int, wn: float | None = None) -> None:
    """The baseline's timer adapts to the visit's n events; with enough visits and the
    last visits' events within lo..hi, the opinion is the area of the lowest rate (with
    cues: of the weighted events ``wn`` = sum_c w_c n_c per tick). Under paths k is the
    path and n its events over all its segments."""
    p, K = s.p, s.O
    visits = r.opt_visits if p.paths else r.visits
    j = k if p.base_timer == "per_area" else 0
    if n > 1:
        r.T[j] = max(1.0, r.T[j] * (1.0 - 0.01 * n))
    elif n == 1:
        r.T[j] = 1.01 * r.T[j]
    else:
        r.T[j] = 1.05 * r.T[j]
    r.last_visits.append(n)
    r.area_visits[k].append((n, t_obs, float(n) if wn is None else wn))
    if p.base_rule == "per_area":   # each area's own last visits hold lo..hi events
        in_range = all(p.base_events_lo <= sum(v[0] for v in r.area_visits[jj])
                       <= p.base_events_hi for jj in range(K))
    else:                           # the last visits to any area do
        in_range = p.base_events_lo <= sum(r.last_visits) <= p.base_events_hi
    if min(visits) >= p.base_min_visits and in_range:
        best, best_rate = -1, math.inf
        for j in range(K):
            ev = sum(v[0] for v in r.area_visits[j])
            ticks = sum(v[1] for v in r.area_visits[j])
            rate = ev / ticks
            if p.cues:   # weighted counts per tick
                rate = math.fsum(v[2] for v in r.area_visits[j]) / ticks
            if rate < best_rate:
                best, best_rate = j, rate
        set_opinion(s, r, best)


def dmmd_update(s: RefState, r: Robot, k: int, xs: list, t_obs: int) -> None:
    """The visit's samples enter area k's belief (interarrival: one per event, no change
    without events; exposure: (n, t_obs)); then the opinion is recomputed."""
    bl = r.belief[k]
    if s.p.estimator == "interarrival":
        for x in xs:
            bl.add_interarrival(x)
        if xs:
            recompute_opinion(s, r)
    else:
        bl.add_exposure(len(xs), t_obs)
        recompute_opinion(s, r)


# --- step 3: Leaving ends -> Measuring (t_obs fixed) ---------------------------------

def enter_area(s: RefState, r: Robot, t: int) -> None:
    p = s.p
    if s.baseline:
        j = r.path if p.paths else r.target     # a path's timer under paths
        t_obs = max(1, math.ceil(r.T[j if p.base_timer == "per_area" else 0]))
    else:
        if p.cues:   # the interval computed with every weight 1
            hi = intervals(s, r, weights=[1.0] * p.n_cues)[1][r.target]
        else:
            bl = r.belief[r.target]
            _, hi = credible_interval(bl.a, bl.b, p.ci_level)
        t_obs = max(1, math.ceil(p.obs_factor * hi))
    r.t_obs = t_obs
    r.visit_events = []
    r.cue_events = [[] for _ in range(p.n_cues)]
    # feedback_prob: whether this visit's measurement will reach the robot
    r.fb_lost = p.feedback_prob < 1.0 and s.fb_rng.random() >= p.feedback_prob
    s.sum_t_obs += t_obs
    s.n_t_obs += 1
    put(s, r, MEASURING, t, t_obs)


# --- step 4: Returning ends -> Nesting (sharing, opinion, t_diss) --------------------

def enter_nest(s: RefState, r: Robot, t: int) -> None:
    p = s.p
    if s.baseline:
        stay = 1 + s.rnd.index(p.init_wait_max)
    else:
        if s.sharing:
            share(s, r, t)
        stay = dissemination_time(s, r)
        s.sum_t_diss += stay
        s.n_t_diss += 1
    r.bcast = r.opinion
    r.heard = {}
    put(s, r, NESTING, t, stay)
    if s.nest_log is not None and not s.baseline:
        s.nest_log["stays"].append((r.idx, t, r.end, r.bcast))
    s.nesting.add(r.idx)


def share(s: RefState, r: Robot, t: int) -> None:
    """dmmd_sharing: the arriving robot moves towards the beliefs of the robots already
    nesting before tick t and still nesting now (share_rule mean or confidence)."""
    p, bots = s.p, s.bots
    others = [j for j in sorted(s.nesting) if bots[j].start < t]
    if p.message_loss > 0.0:
        others = [j for j in others if s.rnd.uniform() >= p.message_loss]
    if not others:
        return
    w_share = p.share_weight
    U = len(r.belief)  # areas, or (area, cue) units with cues
    if p.share_rule == "confidence":
        any_change = False
        for k in range(U):
            bl = r.belief[k]
            bl.a, bl.b, ch = confidence_share(
                bl.a, bl.b, [(bots[j].belief[k].a, bots[j].belief[k].b) for j in others],
                p.prior_a, w_share)
            any_change |= ch
        if any_change:
            recompute_opinion(s, r)
        return
    m = len(others)
    for k in range(U):
        abar = sum(bots[j].belief[k].a for j in others) / m
        bbar = sum(bots[j].belief[k].b for j in others) / m
        bl = r.belief[k]
        bl.a = (1.0 - w_share) * bl.a + w_share * abar
        bl.b = (1.0 - w_share) * bl.b + w_share * bbar
    recompute_opinion(s, r)


# --- step 5: hazard events; perceived events are booked when they happen -------------

def book(s: RefState, r: Robot, k: int, t: int, c: int, cue: int | None = None) -> None:
    """Robot r, measuring area k, perceives c events at tick t: c samples, the first
    x = t - (its previous perceived event, or its arrival), the others x = 0."""
    if not c:
        return
    prev = r.visit_events[-1][0] if r.visit_events else r.start
    first = not r.visit_events
    if cue is not None:  # with cues: x runs from the cue's own previous event, or arrival
        ev = r.cue_events[cue]
        prev = ev[-1][0] if ev else r.start
        first = not ev
        ev.append((t, c))
        if s.samples:
            s.s_cue.extend([cue] * c)
    r.visit_events.append((t, c))
    r.events[k] += c
    s.tot_events += c
    if s.samples:
        for j in range(c):
            s.s_robot.append(r.idx)
            s.s_area.append(k)
            s.s_tick.append(t)
            s.s_x.append(float(t - prev if j == 0 else 0))
            s.s_fa.append(first and j == 0)


def hazards(s: RefState, t: int) -> None:
    """Tick t's real events, each in turn to every robot measuring its area (perceived
    or not; damage on its own draw), then the survivors' false alarms."""
    ev = s.world.events(t)
    if s.p.cues:
        cue_hazards(s, t, ev)
        return
    for k in range(s.K):
        if ev[k] == 0 and s.senses.fa_rate == 0.0:
            continue
        watchers = [r for r in s.bots if r.state == MEASURING and r.target == k]
        real_events(s, t, k, ev[k], watchers)
        if s.senses.fa_rate > 0.0:        # then this tick's false alarms of the survivors
            for r in watchers:
                book(s, r, k, t, s.senses.false_alarms())


def cue_hazards(s: RefState, t: int, ev: list) -> None:
    """With cues: tick t's real events of every (area k, cue c), in the order k * C + c,
    each in turn to every robot measuring area k, as a sample of cue c (detect_prob and
    false alarms are refused with cues)."""
    C = s.p.n_cues
    for u, n in enumerate(ev):
        if n == 0:
            continue
        k, c = divmod(u, C)
        watchers = [r for r in s.bots if r.state == MEASURING and r.target == k]
        real_events(s, t, k, n, watchers, cue=c)


def real_events(s: RefState, t: int, k: int, n: int, watchers: list, cue: int | None = None) -> None:
    """n real events of area k (of cue ``cue``, with cues) at tick t, each in turn to
    every robot of ``watchers`` (those measuring k): perceived with detect_prob (every one
    with cues), then damage, each exposure on its own draw; a destroyed robot leaves
    ``watchers``."""
    for _ in range(n):
        if s.events:
            s.e_tick.append(t)
            s.e_area.append(k)
            if cue is not None:
                s.e_cue.append(cue)
            s.e_watch.append(len(watchers))
        hit = []
        for r in watchers:
            s.tot_exposed += 1
            book(s, r, k, t, s.senses.detected(1) if cue is None else 1, cue=cue)
            if s.damage_rng is not None and s.damage_rng.random() < s.p.damage_prob:
                hit.append(r)
        for r in hit:
            destroy(s, r, t)
            watchers.remove(r)


# --- the tick ------------------------------------------------------------------------

def transitions(s: RefState, t: int) -> None:
    """Steps 0-4 of tick t: breakdowns, then the robots whose state ends at t, by index,
    step by step; then every nesting robot hears every other one (a well-mixed nest)."""
    for r in s.breakdowns.pop(t, ()):                     # 0. breakdowns (by index)
        if r.lost < 0:
            destroy(s, r, t)
    due = s.schedule.pop(t, None)
    if due:
        due.sort(key=lambda r: r.idx)
        for state, step in ((NESTING, leave_nest), (MEASURING, end_visit),
                            (LEAVING, enter_area), (RETURNING, enter_nest)):
            for r in due:                                 # 1.-4., each over the due robots
                if r.state == state and r.end == t:
                    deliver_due(s, r, t)
                    step(s, r, t)
    if not s.baseline and len(s.nesting) > 1:
        for i in s.nesting:
            h = s.bots[i].heard
            for j in s.nesting:
                if j != i:
                    h[j] = s.bots[j].bcast


def terminated(s: RefState, t: int) -> bool:
    """Step 6, after a tick that changed an opinion or lost a robot: extinction, the
    first tick with every survivor decided, and the termination rule."""
    c = counts_now(s)
    K = s.O
    alive = s.N - s.n_lost
    if alive == 0:
        s.end_tick, s.reason = t, REASON_CODE["extinct"]
        return True
    if c[K] == 0 and s.all_decided_tick < 0:
        s.all_decided_tick = t
    term = s.p.termination
    if term == "consensus" and c[K] == 0 and max(c[:K]) == alive:
        s.end_tick, s.reason = t, REASON_CODE["consensus"]
        return True
    if term == "opinion" and c[K] == 0:
        s.end_tick, s.reason = t, REASON_CODE["opinion"]
        return True
    return False


def record_row(s: RefState, t: int) -> None:
    s.ts_tick.append(t)
    s.ts_counts.append(counts_now(s))
    s.ts_events.append(s.tot_events)
    s.ts_lost.append(s.n_lost)


def run_rep(p: Params, rng: np.random.Generator, *, world: World | None = None,
            senses: Senses | None = None, samples: bool = False, robots: bool = False,
            events: bool = False, visit_log: list | None = None,
            nest_log: dict | None = None, risk: tuple | None = None,
            feedback: np.random.Generator | None = None) -> RepRecord:
    """Simulate one repetition tick by tick. ``rng`` drives the robots' decisions;
    ``world`` and ``senses`` default to ones drawn from ``rng`` (:func:`run_batch` gives
    each its own stream, as the engine does). ``risk``: the Generators (breakdowns, damage)
    of the repetition's risk stream, needed when failure_rate or damage_prob is > 0;
    ``feedback``: the Generator of feedback_prob's draws (default ``rng``).

    Testing aids: ``visit_log``, when given, receives ``(robot, area, start, t_obs,
    n_events)`` for every completed visit; ``nest_log`` (a dict) gets lists ``"stays"``
    of ``(robot, start, end, broadcast opinion)`` for every nest stay begun (DMMD family)
    and ``"votes"`` of ``(robot, start, end, {robot: opinion heard})`` at every stay's end."""
    s = new_state(p, rng, world, senses, risk, feedback, samples=samples, events=events,
                  visit_log=visit_log, nest_log=nest_log)
    for t in range(p.max_ticks):
        if t % p.record_every == 0:
            record_row(s, t)
        s.changed = False
        transitions(s, t)
        hazards(s, t)                                     # 5. hazard events
        if s.changed and terminated(s, t):                # 6. termination check
            break
    return record(s, robots)


def record(s: RefState, robots: bool) -> RepRecord:
    """The repetition's record: totals, the time series' last row at the end tick, and
    the samples, events and robots tables asked for."""
    K, N, bots, O = s.K, s.N, s.bots, s.O
    final = counts_now(s)
    if s.ts_tick and s.ts_tick[-1] == s.end_tick:
        s.ts_counts[-1] = final
        s.ts_events[-1] = s.tot_events
        s.ts_lost[-1] = s.n_lost
    else:
        record_row(s, s.end_tick)
    rec = RepRecord(
        end_tick=int(s.end_tick),
        reason=int(s.reason),
        counts=np.asarray(final, dtype=np.int64),
        events_observed=int(s.tot_events),
        events_exposed=int(s.tot_exposed),
        visits=np.asarray([sum(r.visits[k] for r in bots) for k in range(K)], dtype=np.int64),
        samples_per_area=np.asarray([sum(r.events[k] for r in bots) for k in range(K)], dtype=np.int64),
        all_decided_tick=int(s.all_decided_tick),
        sum_t_obs=float(s.sum_t_obs),
        n_t_obs=int(s.n_t_obs),
        sum_t_diss=float(s.sum_t_diss),
        n_t_diss=int(s.n_t_diss),
        ts_tick=np.asarray(s.ts_tick, dtype=np.int64),
        ts_counts=np.asarray(s.ts_counts, dtype=np.int64).reshape(len(s.ts_tick), O + 1),
        ts_events=np.asarray(s.ts_events, dtype=np.int64),
        n_lost=int(s.n_lost), first_loss_tick=int(s.first_loss), skipped_visits=int(s.skipped),
        ts_lost=np.asarray(s.ts_lost, dtype=np.int64),
        feedback_lost=int(s.fb_lost), feedback_pending=sum(len(r.pending) for r in bots),
        option_visits=np.asarray([sum(r.opt_visits[j] for r in bots) for j in range(O)], dtype=np.int64)
        if s.p.paths else None,
    )
    if s.samples:
        rec.samples = {
            "robot": np.asarray(s.s_robot, dtype=np.int64),
            "area": np.asarray(s.s_area, dtype=np.int64),
            "tick": np.asarray(s.s_tick, dtype=np.int64),
            "x": np.asarray(s.s_x, dtype=np.float64),
            "from_arrival": np.asarray(s.s_fa, dtype=bool),
        }
        if s.p.cues and s.p.n_cues > 1:
            rec.samples["cue"] = np.asarray(s.s_cue, dtype=np.int64)
    if s.events:
        rec.events = {"tick": np.asarray(s.e_tick, dtype=np.int64),
                      "area": np.asarray(s.e_area, dtype=np.int64),
                      "watchers": np.asarray(s.e_watch, dtype=np.int64)}
        if s.p.cues and s.p.n_cues > 1:
            rec.events["cue"] = np.asarray(s.e_cue, dtype=np.int64)
    if robots:
        if s.baseline:
            U = K * s.p.n_cues if s.p.cues else K
            a = np.full((N, U), np.nan)
            b = np.full((N, U), np.nan)
        else:
            a = np.asarray([[bl.a for bl in r.belief] for r in bots], dtype=np.float64).reshape(N, -1)
            b = np.asarray([[bl.b for bl in r.belief] for r in bots], dtype=np.float64).reshape(N, -1)
        rec.robots = {
            "opinion": np.asarray([r.opinion for r in bots], dtype=np.int64),
            "a": a,
            "b": b,
            "events": np.asarray([r.events for r in bots], dtype=np.int64).reshape(N, K),
            "visits": np.asarray([r.visits for r in bots], dtype=np.int64).reshape(N, K),
            "lost_tick": np.asarray([r.lost for r in bots], dtype=np.int64),
        }
    return rec


def run_batch(params: Params, *, reps: int, seed: int, point: int, first_rep: int,
              samples: bool, robots: bool, events: bool = False) -> list[RepRecord]:
    """Run repetitions ``first_rep .. first_rep+reps-1``. Repetition r's robots draw from
    ``seeding.rep_generator(seed, point, r)``, its world from
    ``seeding.world_generators(seed, r, K)`` (one per area, independent of the design
    point), its senses from ``seeding.sense_generator(seed, point, r)``, and breakdowns
    and damage from its risk stream ``seeding.risk_generator(seed, r, ...)``, feedback_prob's
    draws from ``seeding.feedback_generator(seed, r)``."""
    return [run_rep(params, rep_generator(seed, point, r),
                    world=World(params, world_generators(seed, r, params.n_areas,
                                                         params.n_cues if params.cues else 1)),
                    senses=Senses(params, sense_generator(seed, point, r)),
                    samples=samples, robots=robots, events=events,
                    risk=(risk_generator(seed, r, BREAKDOWNS), risk_generator(seed, r, DAMAGE)),
                    feedback=feedback_generator(seed, r))
            for r in range(first_rep, first_rep + reps)]
