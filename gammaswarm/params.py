"""Run parameters: one frozen, validated object per configuration.

Every name here is public (CLI ``--set``, sweep files, Parquet columns) and comes from
``SPEC.md``. A configuration is built in layers, later layers winning:

    defaults < preset < algorithm < env < explicit overrides

``preset`` names a reading of the paper (``literal``: SPEC.md as written; ``paper``:
the reading chosen by the first reproduction study; ``text``: SPEC.md plus readings of the
paper's sentences only; ``fitted``: the reading of the second study that reproduces the
most claims; see ``docs/reproduction.md``).
``algorithm`` and ``env`` name the paper's algorithms and environments.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from typing import Any, Mapping

from .errors import ConfigError  # defined there: the command line catches it without NumPy

__all__ = [
    "ConfigError",
    "Params",
    "PARAMETERS",
    "ENVIRONMENTS",
    "PRESETS",
    "make_params",
    "parse_value",
    "parameter_help",
]


# Preset layer: readings of the paper's ambiguous rules. "literal" is SPEC.md section 2 as
# written; "paper" is the reading chosen by the reproduction study (docs/reproduction.md).
PRESETS: dict[str, dict[str, Any]] = {
    "literal": {},
    # Chosen by sweeping the [choice] parameters against the paper's claims
    # (docs/reproduction.md, sweeps/study_*.toml): full posterior instead of the 10-sample
    # window, adoption of the vote's winner, a 3x larger time scale for t_diss (the nest is
    # otherwise almost always empty), and t_diss from the opinion's interval.
    "paper": {"ci_window": 0, "vote_adopt": True, "time_scale": 3000.0, "diss_width": "opinion"},
    # The second reading study (docs/reproduction.md, "The second reading study";
    # sweeps/study_adoption.toml, sweeps/study_baseline.toml):
    # "text": SPEC.md plus two readings of the paper's own sentences, nothing fitted: the
    # vote's winner becomes the opinion (DMMD), and "retract" applies to an opinion that
    # separation gave (an adopted one is kept until own intervals separate).
    "text": {"vote_adopt": True, "adopt_rule": "sticky"},
    # "fitted": the reading of the study that reproduces the most claims (ties: fewest
    # departures from "paper"): paper's window and time scale, sticky adoption, the opinion
    # test at level 0.5, and the baseline's timer and events rule per area.
    "fitted": {"ci_window": 0, "vote_adopt": True, "adopt_rule": "sticky", "time_scale": 3000.0,
               "diss_width": "opinion", "separation_level": 0.5, "base_timer": "per_area",
               "base_rule": "per_area"},
}


#: shapes a parameter value can have (``shape`` metadata). It drives validation, ``--set``
#: parsing, ``--help``, design grids and the Parquet columns (gammaswarm/result.py):
#: ``scalar`` one value; ``per_area`` a list with one number per area (a JSON column plus
#: ``<column>_<k>`` columns); ``schedule`` a list of rows ``[tick, value_0 .. value_{K-1}]``
#: (a JSON column); ``rows`` a list of equally long rows of numbers, one per area
#: (``cue_rates``; a JSON column); ``list`` a list of numbers of any length (``cue_weights``;
#: a JSON column); ``paths`` a list of paths, each a list of area indices (a JSON column).
SHAPES = ("scalar", "per_area", "schedule", "rows", "list", "paths")

#: the kinds of loop switch (``loop`` metadata; engine/specialise.py). The engine compiles
#: one run loop per controller and per on/off state of each other group: a group whose
#: parameters are all at their ``off`` values is folded into the loop as constants (its
#: code pruned away); a group with any parameter on stays runtime values. In this order.
LOOPS = {
    "controller": "the algorithm's controller: always folded",
    "rules": "the proposed decision rules on top of DMMD: large code, often all off",
    "extensions": "the hazard-world and robots-at-risk extensions: likewise",
    "exploration": "the exploration phase and imperfect feedback (issue 22): likewise",
    "composite": "composite options, multi-cue areas and paths (issue 23): likewise",
}

#: parameters that only select layers of other parameters' values (make_params): no
#: implementation reads them
LAYERS = ("env", "preset")


def _p(default: Any, help: str, shape: str = "scalar", choices: tuple[str, ...] = (), lo=None,
       lo_open: bool = False, hi=None, hi_open: bool = False, column: str | None = None,
       follows: str | None = None, codes: dict[str, int] | None = None, loop: str | None = None,
       off: Any = None) -> Any:
    """A parameter field. ``follows``: the name of another parameter whose value this one
    takes when it is not set explicitly (by a preset, an algorithm or the user).
    ``codes``: a name -> code map of gammaswarm/codes.py; the names are the choices, and
    the kernel gets the code (engine/parameters.py).
    ``loop``: the parameter is a switch of the run loop, of that kind of :data:`LOOPS`, and
    ``off`` is its value when it is off (None for a follower: off while it equals its
    leader); the engine's specialisation groups and loop keys are made from these
    (engine/parameters.py). Off is the default: a default run is bit for bit the paper's."""
    if codes is not None:
        choices = tuple(codes)
    if loop is not None and loop not in LOOPS:
        raise ValueError(f"unknown loop {loop!r}")
    meta = {"help": help, "shape": shape, "choices": choices, "lo": lo, "lo_open": lo_open,
            "hi": hi, "hi_open": hi_open, "column": column, "follows": follows, "codes": codes,
            "loop": loop, "off": off}
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


from . import codes
from .algorithms import ALGORITHMS

#: the largest max_ticks (and rate_changes tick): the engine's clock and keys
MAX_TICKS = 2**40

ALGORITHM_NAMES = tuple(ALGORITHMS)


@dataclass(frozen=True)
class Params:
    """All parameters of one run. Units are ticks unless stated."""

    # --- what is simulated -------------------------------------------------------
    algorithm: str = _p("dmmd", "decision algorithm", choices=ALGORITHM_NAMES, loop="controller",
                        off="dmmd")
    env: str = _p("easy", "named environment setting `rates` (easy, difficult, custom)",
                  choices=("easy", "difficult", "custom"))
    preset: str = _p("literal", "reading of the paper: literal (SPEC.md as written), paper, text "
                     "or fitted (docs/reproduction.md)", choices=tuple(PRESETS))
    rates: tuple = _p((1 / 20000, 1 / 10000), "hazard rate per tick of each area; argmin is correct",
                      shape="per_area", lo=0, lo_open=True, column="rate")
    # --- multi-cue areas (docs/model.md, "Composite options: multi-cue areas") ------
    cue_rates: tuple = _p((), "rows [rate_0, ..], one per area, of one hazard rate per cue (each cue its "
                          "own process); replaces rates, which become each row's total; [] for none",
                          shape="rows", loop="composite", off=())
    cue_weights: tuple = _p((), "one weight in [1e-6, 1e6] per cue: an area's hazard is sum_c "
                            "cue_weights[c] * rate_c, its argmin is correct; [] for all 1", shape="list",
                            lo=1e-6, hi=1e6, loop="composite", off=())
    paths: tuple = _p((), "options that are paths over the areas (segments): a list of paths, each a "
                      "list of area indices measured in that order; [] (default): every area is its "
                      "own option (docs/model.md, \"Paths\")", shape="paths", loop="composite", off=())
    n_robots: int = _p(50, "swarm size N", lo=1)
    # --- the hazard world (gammaswarm/engine/world.py) ---------------------------
    hazard: str = _p("poisson", "hazard process of each area: poisson, or weibull renewal gaps",
                     codes=codes.HAZARDS)
    weibull_shape: float = _p(1.0, "Weibull shape beta of the gaps (hazard = weibull); mean gap 1/rate; below 0.1 "
                              "the mean is carried by ever rarer gaps (docs/model.md)",
                              lo=0.1, hi=1000)
    rate_changes: tuple = _p((), "rows [tick, rate_0, ..]: from that tick the rates are the row's; ticks whole, "
                             "increasing, <= 2^40",
                             shape="schedule", loop="extensions", off=())
    detect_prob: float = _p(1.0, "probability that a measuring robot notices each real event",
                            lo=0, lo_open=True, hi=1, loop="extensions", off=1.0)
    false_alarm_rate: float = _p(0.0, "spurious events per tick a measuring robot perceives", lo=0,
                                 loop="extensions", off=0.0)
    forget: float = _p(0.0, "belief decay towards the prior before each new sample (extension)",
                       lo=0, hi=1, hi_open=True, loop="extensions", off=0.0)
    # --- controller --------------------------------------------------------------
    init_wait_max: int = _p(500, "first nest stay is uniform in [1, init_wait_max]", lo=1)
    travel_ticks: int = _p(100, "duration of Leaving and of Returning", lo=1)
    # --- belief ------------------------------------------------------------------
    prior_a: float = _p(2.0, "prior shape a of InvGamma(a, b) on the mean interarrival time; "
                        "below 1 it must keep the prior's interval within double precision "
                        "(>= 0.0054 at ci_level 0.95), above 1e6 the quantiles lose accuracy "
                        "(docs/model.md)", lo=0, lo_open=True, hi=1e6)
    prior_b: float = _p(4000.0, "prior scale b (ticks)", lo=0, lo_open=True)
    estimator: str = _p("interarrival", "belief update: interarrival (paper) or exposure (a+=n, b+=t_obs)",
                        codes=codes.ESTIMATORS, loop="extensions", off="interarrival")
    ci_window: int = _p(10, "ring buffer of own samples (visits for exposure); 0 keeps all", lo=0)
    ci_level: float = _p(0.95, "level of the equal-tailed credible interval", lo=0, lo_open=True,
                         hi=1, hi_open=True)
    separation_level: float = _p(0.95, "level of the intervals of the opinion (separation) test; "
                                 "ci_level still sets t_obs and t_diss", lo=0, lo_open=True, hi=1,
                                 hi_open=True, follows="ci_level", loop="extensions")
    # --- dissemination -----------------------------------------------------------
    c_diss: float = _p(500.0, "t_diss = min(c_diss / (w + diss_offset), t_diss_max)", lo=0, lo_open=True)
    diss_offset: float = _p(0.2, "offset added to the scaled CI width w", lo=0, lo_open=True)
    t_diss_max: int = _p(2500, "cap on the dissemination time", lo=1)
    time_scale: float = _p(1000.0, "CI width is divided by this before t_diss (paper: 1000)",
                           lo=0, lo_open=True)
    diss_width: str = _p("max", "CI width used for t_diss: max over areas, or the opinion's area",
                         codes=codes.DISS_WIDTHS)
    message_loss: float = _p(0.0, "probability that a ballot or a shared belief is lost", lo=0, hi=1,
                             hi_open=True, loop="extensions", off=0.0)
    # --- choosing where to go ----------------------------------------------------
    warmup_samples: int = _p(8, "ignore votes until this many own samples in every area", lo=0)
    vote_adopt: bool = _p(False, "adopt the vote's winner as opinion (kept as adopt_rule says)")
    adopt_rule: str = _p("belief_change", "with vote_adopt: drop the adopted opinion at the next belief "
                         "change, or keep it (sticky) until own intervals separate or a vote replaces it",
                         codes=codes.ADOPT_RULES)
    obs_factor: float = _p(2.0, "t_obs = obs_factor * hi(target)", lo=0, lo_open=True)
    share_weight: float = _p(0.5, "dmmd_sharing: weight of the nest mean in the shared update",
                             lo=0, hi=1)
    # --- robots at risk and the paper's proposed rules (docs/model.md, "Robots at risk") ---
    damage_prob: float = _p(0.0, "probability that a real hazard event destroys each robot measuring "
                            "there", lo=0, hi=1, loop="extensions", off=0.0)
    failure_rate: float = _p(0.0, "spontaneous breakdowns per robot and tick (a Poisson process)", lo=0,
                             loop="extensions", off=0.0)
    share_rule: str = _p("mean", "sharing: mean of the nest's beliefs, or confidence-weighted",
                         codes=codes.SHARE_RULES, loop="rules", off="mean")
    target_rule: str = _p("vote", "where an undecided or tied robot goes: vote (random), or info_gain",
                          codes=codes.TARGET_RULES, loop="rules", off="vote")
    skip_margin: float = _p(0.0, "skip the visit when the intervals are separated by more than this "
                            "fraction of the wider one (0: never)", lo=0, loop="rules", off=0.0)
    # --- exploration and feedback (docs/model.md, "Exploration and feedback") -------
    explore_visits: int = _p(0, "DMMD: each robot's first explore_visits x K visits go round-robin "
                             "over the areas, without votes (0: no exploration phase)", lo=0,
                             hi=10**6, loop="exploration", off=0)
    feedback_prob: float = _p(1.0, "probability that a visit's measurement reaches its robot (a lost "
                              "one changes nothing)", lo=0, lo_open=True, hi=1,
                              loop="exploration", off=1.0)
    feedback_delay: int = _p(0, "ticks from a visit's end until its measurement is applied, at the "
                             "robot's next state change", lo=0, hi=2**40,
                             loop="exploration", off=0)
    # --- baseline ----------------------------------------------------------------
    base_t_obs: float = _p(1000.0, "baseline: initial observation timer", lo=1)
    base_timer: str = _p("shared", "baseline: one observation timer for all areas, or one per area",
                         codes=codes.BASE_TIMERS)
    base_balance: int = _p(5, "baseline: visit the least visited area when counts differ by more",
                           lo=0)
    base_min_visits: int = _p(10, "baseline: visits per area before an opinion is possible", lo=1)
    base_window: int = _p(10, "baseline: number of last visits the event-count rule looks at", lo=1)
    base_events_lo: int = _p(8, "baseline: least events in the last base_window visits", lo=0)
    base_events_hi: int = _p(16, "baseline: most events in the last base_window visits", lo=0)
    base_rule: str = _p("pooled", "baseline: the events rule over the last base_window visits to any "
                        "area (pooled), or over each area's last base_window visits (per_area)",
                        codes=codes.BASE_RULES)
    # --- run control -------------------------------------------------------------
    termination: str = _p("consensus", "stop at consensus, opinion (no robot undecided), or none",
                          codes=codes.TERMINATIONS)
    max_ticks: int = _p(10_000_000, "cap on run length (ticks)", lo=1, hi=2**40)  # = MAX_TICKS
    record_every: int = _p(10_000, "timeseries sampling period (ticks)", lo=1)

    # -------------------------------------------------------------------------------
    @property
    def n_areas(self) -> int:
        return len(self.rates)

    @property
    def n_cues(self) -> int:
        """Cues per area: the length of ``cue_rates``' rows (1 without cue_rates)."""
        return len(self.cue_rates[0]) if self.cue_rates else 1

    @property
    def weights(self) -> tuple:
        """``cue_weights``, or 1 for every cue."""
        return tuple(self.cue_weights) if self.cue_weights else (1.0,) * self.n_cues

    @property
    def cues(self) -> bool:
        """Multi-cue areas are on: more than one cue, or a weight other than 1 (one cue of
        weight 1 is today's model, on today's code path)."""
        return self.n_cues > 1 or any(w != 1.0 for w in self.weights)

    @property
    def hazards(self) -> tuple:
        """Each area's hazard sum_c w_c rate_c at tick 0 (``rates`` themselves without cues)."""
        if not self.cues:
            return tuple(self.rates)
        rows = self.cue_rates or tuple((r,) for r in self.rates)
        return tuple(math.fsum(w * x for w, x in zip(self.weights, row)) for row in rows)

    @property
    def n_options(self) -> int:
        """What robots vote on, hold opinions about and are scored on: the paths, or (no
        ``paths``) the areas."""
        return len(self.paths) if self.paths else self.n_areas

    @property
    def options(self) -> tuple:
        """Every option's segments (areas), in visiting order: ``paths``, or each area alone."""
        return self.paths if self.paths else tuple((k,) for k in range(self.n_areas))

    def correct_option_at(self, tick: int) -> int:
        """The option of least true hazard at ``tick`` (a path's: the sum of its segments'
        rates), or -1 when the least is tied; without ``paths`` correct_area_of those rates."""
        rates = self.rates_at(tick)
        if not self.paths:  # with cues: the weighted hazards (rate_changes are refused with cues)
            return correct_area_of(rates) if self.rate_changes else self.correct_area
        return correct_area_of([sum(rates[k] for k in path) for path in self.paths])

    @property
    def correct_area(self) -> int:
        """Index of the unique safest area under ``rates`` (the rates at tick 0), or -1
        when the lowest rate is tied; with cues, of the lowest weighted hazard
        (``hazards``). With ``rate_changes`` a run's answer is :func:`correct_area_of` the
        rates in force at its end."""
        return correct_area_of(self.hazards)

    def rates_at(self, tick: int) -> tuple:
        """The rates in force at ``tick``: those of the last ``rate_changes`` row with a
        tick <= ``tick``, else ``rates``."""
        current = self.rates
        for row in self.rate_changes:
            if row[0] <= tick:
                current = tuple(row[1:])
        return current

    def to_dict(self) -> dict[str, Any]:
        """Plain values: per-area vectors as lists, schedules as lists of lists."""
        d = dataclasses.asdict(self)
        for name, f in PARAMETERS.items():
            if f.metadata["shape"] == "per_area":
                d[name] = list(d[name])
            elif f.metadata["shape"] in ("schedule", "rows", "paths"):
                d[name] = [list(row) for row in d[name]]
            elif f.metadata["shape"] == "list":
                d[name] = list(d[name])
        return d

    def replace(self, **overrides: Any) -> "Params":
        """A copy with ``overrides``. A parameter that follows another (``separation_level``
        follows ``ci_level``) and equals it keeps following it when only the other changes."""
        d = self.to_dict()
        for name, leader in FOLLOWERS.items():
            if leader in overrides and name not in overrides and d[name] == d[leader]:
                del d[name]
        return make_params(d | overrides)


def correct_area_of(rates) -> int:
    """Index of the unique lowest rate, or -1 when it is tied."""
    lo = min(rates)
    winners = [k for k, r in enumerate(rates) if r == lo]
    return winners[0] if len(winners) == 1 else -1


PARAMETERS: dict[str, dataclasses.Field] = {f.name: f for f in dataclasses.fields(Params)}
# parameter -> the parameter whose value it takes unless set explicitly
FOLLOWERS: dict[str, str] = {n: f.metadata["follows"] for n, f in PARAMETERS.items()
                             if f.metadata.get("follows")}
_DEFAULTS = {name: (f.default if f.default is not dataclasses.MISSING else f.default_factory())
             for name, f in PARAMETERS.items()}

ENVIRONMENTS: dict[str, tuple[float, ...]] = {
    "easy": (1 / 20000, 1 / 10000),
    "difficult": (1 / 20000, 1 / 15000),
}

# Algorithm layer: parameter defaults an algorithm brings (gammaswarm/algorithms.py).
ALGORITHM_DEFAULTS: dict[str, dict[str, Any]] = {n: a.defaults for n, a in ALGORITHMS.items()}

def _type_name(f: dataclasses.Field) -> str:
    shape = f.metadata["shape"]
    if shape == "per_area":
        return "list of floats, one per area"
    if shape == "schedule":
        return "list of [tick, rate_0, ..] rows"
    if shape == "rows":
        return "list of [rate_0, ..] rows, one per area"
    if shape == "list":
        return "list of floats"
    if shape == "paths":
        return "list of lists of area indices"
    return {int: "int", float: "float", bool: "bool", str: "string"}.get(
        type(_DEFAULTS[f.name]), "value")


def _number(name: str, x: Any, what: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not _finite(x):
        raise ConfigError(f"{name}: {what} must be a finite number, got {_show(x)}")
    return float(x)


def _finite(x: int | float) -> bool:
    """math.isfinite, false (not OverflowError) for an int beyond any float."""
    try:
        return math.isfinite(x)
    except OverflowError:
        return False


def _show(x: Any) -> str:
    """A number for a message: an int of hundreds of digits as its order of magnitude."""
    if isinstance(x, int) and not isinstance(x, bool) and abs(x) >= 10**21:
        return f"{'-' if x < 0 else ''}~1e{int(math.log10(abs(x)))}"
    return repr(x)


#: the largest int an integer parameter takes (the engine's int64)
MAX_INT = 2**63 - 1


def _list(name: str, value: Any, what: str) -> list:
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
        raise ConfigError(f"{name} must be {what}, got {value!r}")
    return list(value)


def _per_area(name: str, value: Any, meta: Mapping) -> tuple:
    items = _list(name, value, "a list of numbers")
    if any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in items):
        raise ConfigError(f"{name} must be a list of numbers, got {value!r}")
    out = []
    for x in items:
        try:
            if not _finite(x):
                raise ConfigError("")
            out.append(_bounded(name, float(x), meta))
        except ConfigError:
            raise ConfigError(f"{name} must be finite and {'>' if meta['lo_open'] else '>='} {meta['lo']}, "
                              f"got {_show(x)}") from None
    out = tuple(out)
    if len(out) < 2:
        raise ConfigError(f"{name} needs at least two areas, got {len(out)}")
    return out


def _schedule(name: str, value: Any) -> tuple:
    """Rows ``[tick, rate_0, ..]``: ticks whole, >= 0 and strictly increasing; rates > 0.
    Row lengths are checked against the number of areas in :func:`make_params`."""
    rows = []
    for row in _list(name, value, "a list of [tick, rate_0, rate_1, ..] rows"):
        row = _list(name, row, "a list of [tick, rate_0, rate_1, ..] rows")
        if len(row) < 3:
            raise ConfigError(f"{name}: row {row!r} needs a tick and a rate per area")
        tick = _number(name, row[0], "a change tick")
        if not tick.is_integer() or tick < 0 or tick > MAX_TICKS:
            raise ConfigError(f"{name}: change ticks must be whole, >= 0 and <= {MAX_TICKS} (the "
                              f"largest max_ticks), got {_show(row[0])}")
        rates = tuple(_number(name, x, "a rate") for x in row[1:])
        if min(rates) <= 0:
            raise ConfigError(f"{name}: rates must be > 0, got row {row!r}")
        if rows and tick <= rows[-1][0]:
            raise ConfigError(f"{name}: change ticks must be strictly increasing, got {int(tick)} "
                              f"after {rows[-1][0]}")
        rows.append((int(tick),) + rates)
    return tuple(rows)


def _positive(name: str, x: Any, what: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not _finite(x) or not x > 0:
        raise ConfigError(f"{name}: {what} must be finite numbers > 0, got {_show(x)}")
    return float(x)


def _rows(name: str, value: Any) -> tuple:
    """``cue_rates``: [] (none), or at least two equally long, non-empty rows of rates > 0."""
    rows = []
    for row in _list(name, value, "a list of [rate_0, rate_1, ..] rows, one per area"):
        row = _list(name, row, "a list of [rate_0, rate_1, ..] rows, one per area")
        if not row:
            raise ConfigError(f"{name}: every area needs at least one cue rate, got an empty row")
        rows.append(tuple(_positive(name, x, "rates") for x in row))
    if len(rows) == 1:
        raise ConfigError(f"{name} needs at least two areas (rows), got 1")
    if len({len(row) for row in rows}) > 1:
        raise ConfigError(f"{name} is ragged: every area needs the same number of cues, got rows of "
                          f"{', '.join(str(len(row)) for row in rows)} rates")
    return tuple(rows)


def _paths(name: str, value: Any) -> tuple:
    """A list of paths, each a non-empty list of whole area indices >= 0. Which areas
    exist, repeats and duplicates are checked in :func:`_check_paths`."""
    out = []
    for path in _list(name, value, "a list of paths, each a list of area indices"):
        path = _list(name, path, "a list of paths, each a list of area indices")
        if not path:
            raise ConfigError(f"{name}: a path needs at least one area, got []")
        for k in path:
            if isinstance(k, bool) or not isinstance(k, (int, float)) or not _finite(k) \
                    or not float(k).is_integer() or k < 0:
                raise ConfigError(f"{name}: area indices must be whole numbers >= 0, got {_show(k)}")
        out.append(tuple(int(k) for k in path))
    return tuple(out)


def _bounded(name: str, value: Any, meta: Mapping) -> Any:
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (value < lo or (meta["lo_open"] and value == lo)):
        raise ConfigError(f"{name} must be {'>' if meta['lo_open'] else '>='} {lo}, got {_show(value)}")
    if hi is not None and (value > hi or (meta["hi_open"] and value == hi)):
        raise ConfigError(f"{name} must be {'<' if meta['hi_open'] else '<='} {hi}, got {_show(value)}")
    return value


def _coerce(name: str, value: Any) -> Any:
    """Convert ``value`` to the type of parameter ``name`` or raise ConfigError."""
    f = PARAMETERS[name]
    meta = f.metadata
    default = _DEFAULTS[name]
    if meta["shape"] == "per_area":
        return _per_area(name, value, meta)
    if meta["shape"] == "schedule":
        return _schedule(name, value)
    if meta["shape"] == "rows":
        return _rows(name, value)
    if meta["shape"] == "list":
        out = tuple(_positive(name, x, "weights") for x in _list(name, value, "a list of numbers"))
        for x in out:
            if not meta["lo"] <= x <= meta["hi"]:
                raise ConfigError(f"{name}: weights must be in [{meta['lo']:g}, {meta['hi']:g}], got {_show(x)}")
        return out
    if meta["shape"] == "paths":
        return _paths(name, value)
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{name} must be true or false, got {value!r}")
    if isinstance(default, int):
        if isinstance(value, bool):
            raise ConfigError(f"{name} must be an integer, got {value!r}")
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if not isinstance(value, int):
            raise ConfigError(f"{name} must be an integer, got {value!r}")
        if abs(value) > MAX_INT and meta.get("hi") is None:
            raise ConfigError(f"{name} must be <= {MAX_INT} (int64), got {_show(value)}")
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{name} must be a number, got {value!r}")
        if not _finite(value):
            raise ConfigError(f"{name} must be finite, got {_show(value)}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{name} must be finite, got {value!r}")
    elif isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"{name} must be a string, got {value!r}")
        if meta["choices"] and value not in meta["choices"]:
            raise ConfigError(f"{name} must be one of {', '.join(meta['choices'])}; got {value!r}")
        return value
    return _bounded(name, value, meta)


def coerce_value(name: str, value: Any) -> Any:
    """``value`` as parameter ``name`` takes it (validated alone, without the other
    parameters); raises ConfigError."""
    return _coerce(name, value)


def unknown_key_error(key: str, valid: list[str] | None = None) -> ConfigError:
    valid = valid if valid is not None else list(PARAMETERS)
    return ConfigError(f"unknown parameter {key!r}; valid parameters: {', '.join(valid)}")


def make_params(overrides: Mapping[str, Any] | None = None, **kw: Any) -> Params:
    """Build validated Params from named layers and explicit overrides.

    ``algorithm``, ``env`` and ``preset`` select layers; any other key overrides one
    parameter. Setting ``rates`` explicitly makes ``env`` "custom" unless ``env`` is
    also given and its rates match.
    """
    given = dict(overrides or {}) | kw
    for key in given:
        if key not in PARAMETERS:
            raise unknown_key_error(key)
    values = {k: _coerce(k, v) for k, v in given.items()}
    if values.get("cue_rates"):
        # cue_rates replaces rates: rates are each area's unweighted total. Both given is an
        # error, unless rates are exactly those totals (a runs row or Params.to_dict has both)
        totals = tuple(math.fsum(row) for row in values["cue_rates"])
        if "rates" in values and tuple(values["rates"]) != totals:
            raise ConfigError("give rates or cue_rates, not both: cue_rates replaces rates (which "
                              "become each area's total rate)")
        values["rates"] = totals
    preset = values.get("preset", _DEFAULTS["preset"])
    algorithm = values.get("algorithm", _DEFAULTS["algorithm"])
    env = values.get("env")
    layered = dict(_DEFAULTS)
    layered.update(PRESETS[preset])
    layered.update(ALGORITHM_DEFAULTS[algorithm])
    if env is not None and env != "custom":
        layered["rates"] = ENVIRONMENTS[env]
    layered.update(values)
    for name, leader in FOLLOWERS.items():
        if name not in values and name not in PRESETS[preset] and name not in ALGORITHM_DEFAULTS[algorithm]:
            layered[name] = layered[leader]
    if env is None:
        layered["env"] = next((n for n, r in ENVIRONMENTS.items() if tuple(r) == tuple(layered["rates"])),
                              "custom")
    elif env != "custom" and tuple(layered["rates"]) != tuple(ENVIRONMENTS[env]):
        layered["env"] = "custom"
    elif env == "custom" and "rates" not in values:
        raise ConfigError("env = custom needs explicit rates")
    layered["rates"] = tuple(layered["rates"])
    layered["paths"] = tuple(tuple(path) for path in layered["paths"])
    p = Params(**layered)
    if p.base_events_lo > p.base_events_hi:
        raise ConfigError(f"base_events_lo ({p.base_events_lo}) must not exceed base_events_hi "
                          f"({p.base_events_hi})")
    _check_cues(p)
    _check_world(p)
    _check_rules(p)
    return p


def _check_cues(p: Params) -> None:
    """Multi-cue areas: weights one per cue, and the combinations refused with cues
    (docs/model.md, "Composite options: multi-cue areas")."""
    if p.cue_weights and len(p.cue_weights) != p.n_cues:
        raise ConfigError(f"cue_weights has {len(p.cue_weights)} weights; give one per cue "
                          f"({p.n_cues}{' in each row of cue_rates' if p.cue_rates else ': no cue_rates'})")
    if not p.cues:
        return
    refused = [(p.rate_changes, "rate_changes"), (p.detect_prob < 1.0, "detect_prob < 1"),
               (p.false_alarm_rate > 0, "false_alarm_rate > 0"), (p.feedback_prob < 1.0, "feedback_prob < 1"),
               (p.feedback_delay > 0, "feedback_delay > 0"), (p.target_rule == "info_gain", "target_rule = info_gain"),
               (p.skip_margin > 0, "skip_margin > 0")]
    for on, what in refused:
        if on:
            raise ConfigError(f"{what} is not supported with multi-cue areas (cue_rates with more "
                              f"than one cue, or cue_weights other than 1)")


def _check_world(p: Params) -> None:
    """Cross-checks of the hazard world that single values cannot show, the priors'
    reach in double precision, and the work one repetition may take (budget.py)."""
    K = p.n_areas
    for row in p.rate_changes:
        if len(row) != K + 1:
            raise ConfigError(f"rate_changes: row {list(row)} has {len(row) - 1} rates; "
                              f"rates has {K} areas")
    _check_paths(p)
    _check_prior(p)
    from .budget import check_work
    check_work(p)


def _check_paths(p: Params) -> None:
    """``paths`` (docs/model.md, "Paths"): at least two, over existing areas, no area twice
    on a path, no two paths over the same areas, every area on some path; and the
    extensions paths do not support refused (each in one line)."""
    if not p.paths:
        return
    K = p.n_areas
    if len(p.paths) < 2:
        raise ConfigError(f"paths: needs at least two paths, got {len(p.paths)}")
    seen = {}
    for j, path in enumerate(p.paths):
        for k in path:
            if k >= K:
                raise ConfigError(f"paths: path {j} {list(path)} has area {k}; rates has {K} areas "
                                  f"(0..{K - 1})")
        if len(set(path)) != len(path):
            raise ConfigError(f"paths: path {j} {list(path)} holds an area more than once")
        key = frozenset(path)
        if key in seen:
            raise ConfigError(f"paths: paths {seen[key]} and {j} are over the same areas "
                              f"{sorted(key)} (a duplicate path)")
        seen[key] = j
    unused = sorted(set(range(K)) - {k for path in p.paths for k in path})
    if unused:
        raise ConfigError(f"paths: area {unused[0]} is on no path (every area must be a segment of "
                          f"some path)")
    refused = [("multi-cue areas (cue_rates, cue_weights)", p.cues),
               ("rate_changes", bool(p.rate_changes)), ("target_rule = info_gain", p.target_rule != "vote"),
               ("skip_margin", p.skip_margin > 0), ("explore_visits", p.explore_visits > 0)]
    if ALGORITHMS[p.algorithm].controller == "baseline":
        refused.append(("feedback_prob/feedback_delay with the baseline",
                        p.feedback_prob < 1.0 or p.feedback_delay > 0))
    for what, on in refused:
        if on:
            raise ConfigError(f"paths: {what} is not supported with paths (docs/model.md, \"Paths\")")


#: the prior's credible interval must end within [TINY_QUANTILE, 1 / TINY_QUANTILE] of
#: gammaincinv's scale: beyond it the quantile is subnormal (inaccurate) or zero (an
#: interval end of infinity), docs/model.md, "Numerical notes"
TINY_QUANTILE = 1e-300


def _log_lower_quantile(a: float, level: float) -> float:
    """ln gammaincinv(a, (1 - level) / 2) for a < 1, from P(a, x) ~ x^a / Gamma(a + 1)
    (exact to a relative 1e-3 of the logarithm where the quantile is below 1e-10)."""
    return (math.log((1.0 - level) / 2.0) + math.lgamma(a + 1.0)) / a


def _prior_a_min(level: float, log_floor: float) -> float:
    lo, hi = 1e-12, 1.0
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        if _log_lower_quantile(mid, level) < log_floor:
            lo = mid
        else:
            hi = mid
    return hi


def _check_prior(p: Params) -> None:
    """A prior shape below 1 puts the upper end of the prior's interval at
    prior_b / gammaincinv(prior_a, (1 - level)/2), which leaves double precision fast
    (at level 0.95: ~10^-1600 for prior_a = 0.001)."""
    if p.prior_a >= 1.0:
        return
    log_floor = math.log(TINY_QUANTILE) + max(0.0, math.log(p.prior_b))
    for name in ("ci_level", "separation_level"):
        level = getattr(p, name)
        if _log_lower_quantile(p.prior_a, level) < log_floor:
            raise ConfigError(f"prior_a={p.prior_a:g} with {name}={level} and prior_b={p.prior_b:g} "
                              f"puts the prior's interval end beyond double precision; prior_a "
                              f"must be >= {_prior_a_min(level, log_floor):.3g} here "
                              f"(docs/model.md, \"Numerical notes\")")


def _check_rules(p: Params) -> None:
    """A decision rule switched on where the algorithm has nothing for it to change is an
    error, not silently ignored (docs/model.md, "Robots at risk")."""
    alg = ALGORITHMS[p.algorithm]
    if p.share_rule != "mean" and not alg.sharing:
        sharing = ", ".join(n for n, a in ALGORITHMS.items() if a.sharing)
        raise ConfigError(f"share_rule = {p.share_rule} needs an algorithm that shares beliefs "
                          f"({sharing}); {p.algorithm} does not")
    if alg.controller == "baseline":
        if p.target_rule != "vote":
            raise ConfigError(f"target_rule = {p.target_rule} needs a DMMD algorithm; baseline "
                              f"has no belief to measure information by")
        if p.skip_margin > 0:
            raise ConfigError("skip_margin needs a DMMD algorithm; baseline has no credible intervals")
        if p.explore_visits > 0:
            raise ConfigError("explore_visits needs a DMMD algorithm; baseline has no vote to hold "
                              "back")


def parse_value(text: str) -> Any:
    """Parse a command-line value as a TOML value (``[1e-4,2e-4]``, ``true``, ``0.5``);
    a bare word that is not TOML is taken as a string (``diss_width=opinion``)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    except ValueError:  # an integer of more than 4300 digits (Python's int limit)
        raise ConfigError(f"value {text[:20]}... is too long a number") from None


def parse_assignment(item: str) -> tuple[str, Any]:
    """Parse ``key=value`` from ``--set``."""
    if "=" not in item:
        raise ConfigError(f"--set expects key=value, got {item!r}")
    key, _, text = item.partition("=")
    key = key.strip()
    if key not in PARAMETERS:
        raise unknown_key_error(key)
    return key, parse_value(text.strip())


def parameter_help() -> list[tuple[str, str, str, str]]:
    """(name, type, default, meaning) for every parameter, for --help and docs."""
    rows = []
    for name, f in PARAMETERS.items():
        default = _DEFAULTS[name]
        if isinstance(default, tuple):
            default = "[" + ", ".join(f"{r:g}" for r in default) + "]"
        elif isinstance(default, bool):
            default = str(default).lower()
        if f.metadata.get("follows"):
            default = f"= {f.metadata['follows']}"
        meaning = f.metadata["help"]
        if (bounds := _range_text(f.metadata)):
            meaning += f"; {bounds}"
        rows.append((name, _type_name(f), str(default), meaning))
    return rows


def _range_text(meta: Mapping) -> str:
    """The bounds a parameter's metadata sets, for --help: '> 0', 'in [0.1, 1000]'."""
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is None and hi is None:
        return ""
    def num(x):
        return str(x) if isinstance(x, int) else f"{x:g}"

    if hi is None:
        return f"{'>' if meta['lo_open'] else '>='} {num(lo)}"
    if lo is None:
        return f"{'<' if meta['hi_open'] else '<='} {num(hi)}"
    return f"in {'(' if meta['lo_open'] else '['}{num(lo)}, {num(hi)}{')' if meta['hi_open'] else ']'}"
