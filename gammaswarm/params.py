"""Run parameters: one frozen, validated object per configuration.

Every name here is public (CLI ``--set``, sweep files, Parquet columns) and comes from
``SPEC.md``. A configuration is built in layers, later layers winning:

    defaults < preset < algorithm < env < explicit overrides

``preset`` names a reading of the paper (``literal``: SPEC.md as written; ``paper``:
the reading that best reproduces the paper's claims, see ``docs/reproduction.md``).
``algorithm`` and ``env`` name the paper's algorithms and environments.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from typing import Any, Mapping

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


class ConfigError(ValueError):
    """A configuration problem, reported to the user as one line."""


def _p(default: Any, help: str, kind: str | None = None, choices: tuple[str, ...] = (), lo=None,
       lo_open: bool = False, hi=None, hi_open: bool = False) -> Any:
    meta = {"help": help, "kind": kind, "choices": choices, "lo": lo, "lo_open": lo_open,
            "hi": hi, "hi_open": hi_open}
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


from .algorithms import ALGORITHMS

ALGORITHM_NAMES = tuple(ALGORITHMS)


@dataclass(frozen=True)
class Params:
    """All parameters of one run. Units are ticks unless stated."""

    # --- what is simulated -------------------------------------------------------
    algorithm: str = _p("dmmd", "decision algorithm", choices=ALGORITHM_NAMES)
    env: str = _p("easy", "named environment setting `rates` (easy, difficult, custom)",
                  choices=("easy", "difficult", "custom"))
    preset: str = _p("literal", "reading of the paper: literal (SPEC.md as written) or paper",
                     choices=("literal", "paper"))
    rates: tuple = _p((1 / 20000, 1 / 10000), "hazard rate per tick of each area; argmin is correct",
                      kind="rates")
    n_robots: int = _p(50, "swarm size N", lo=1)
    # --- controller --------------------------------------------------------------
    init_wait_max: int = _p(500, "first nest stay is uniform in [1, init_wait_max]", lo=1)
    travel_ticks: int = _p(100, "duration of Leaving and of Returning", lo=1)
    # --- belief ------------------------------------------------------------------
    prior_a: float = _p(2.0, "prior shape a of InvGamma(a, b) on the mean interarrival time",
                        lo=0, lo_open=True)
    prior_b: float = _p(4000.0, "prior scale b (ticks)", lo=0, lo_open=True)
    estimator: str = _p("interarrival", "belief update: interarrival (paper) or exposure (a+=n, b+=t_obs)",
                        choices=("interarrival", "exposure"))
    ci_window: int = _p(10, "ring buffer of own samples (visits for exposure); 0 keeps all", lo=0)
    ci_level: float = _p(0.95, "level of the equal-tailed credible interval", lo=0, lo_open=True,
                         hi=1, hi_open=True)
    # --- dissemination -----------------------------------------------------------
    c_diss: float = _p(500.0, "t_diss = min(c_diss / (w + diss_offset), t_diss_max)", lo=0, lo_open=True)
    diss_offset: float = _p(0.2, "offset added to the scaled CI width w", lo=0, lo_open=True)
    t_diss_max: int = _p(2500, "cap on the dissemination time", lo=1)
    time_scale: float = _p(1000.0, "CI width is divided by this before t_diss (paper: 1000)",
                           lo=0, lo_open=True)
    diss_width: str = _p("max", "CI width used for t_diss: max over areas, or the opinion's area",
                         choices=("max", "opinion"))
    message_loss: float = _p(0.0, "probability that a ballot or a shared belief is lost", lo=0, hi=1,
                             hi_open=True)
    # --- choosing where to go ----------------------------------------------------
    warmup_samples: int = _p(8, "ignore votes until this many own samples in every area", lo=0)
    vote_adopt: bool = _p(False, "adopt the vote's winner as opinion until the next belief change")
    obs_factor: float = _p(2.0, "t_obs = obs_factor * hi(target)", lo=0, lo_open=True)
    share_weight: float = _p(0.5, "dmmd_sharing: weight of the nest mean in the shared update",
                             lo=0, hi=1)
    # --- robots at risk and the paper's proposed rules (docs/model.md, "Robots at risk") ---
    damage_prob: float = _p(0.0, "probability that a real hazard event destroys each robot measuring "
                            "there", lo=0, hi=1)
    failure_rate: float = _p(0.0, "spontaneous breakdowns per robot and tick (a Poisson process)", lo=0)
    share_rule: str = _p("mean", "sharing: mean of the nest's beliefs, or confidence-weighted",
                         choices=("mean", "confidence"))
    target_rule: str = _p("vote", "where an undecided or tied robot goes: vote (random), or info_gain",
                          choices=("vote", "info_gain"))
    skip_margin: float = _p(0.0, "skip the visit when the intervals are separated by more than this "
                            "fraction of the wider one (0: never)", lo=0)
    # --- baseline ----------------------------------------------------------------
    base_t_obs: float = _p(1000.0, "baseline: initial observation timer", lo=1)
    base_balance: int = _p(5, "baseline: visit the least visited area when counts differ by more",
                           lo=0)
    base_min_visits: int = _p(10, "baseline: visits per area before an opinion is possible", lo=1)
    base_window: int = _p(10, "baseline: number of last visits the event-count rule looks at", lo=1)
    base_events_lo: int = _p(8, "baseline: least events in the last base_window visits", lo=0)
    base_events_hi: int = _p(16, "baseline: most events in the last base_window visits", lo=0)
    # --- run control -------------------------------------------------------------
    termination: str = _p("consensus", "stop at consensus, opinion (no robot undecided), or none",
                          choices=("consensus", "opinion", "none"))
    max_ticks: int = _p(10_000_000, "cap on run length (ticks)", lo=1, hi=2**40)
    record_every: int = _p(10_000, "timeseries sampling period (ticks)", lo=1)

    # -------------------------------------------------------------------------------
    @property
    def n_areas(self) -> int:
        return len(self.rates)

    @property
    def correct_area(self) -> int:
        """Index of the unique safest area, or -1 when the lowest rate is tied."""
        lo = min(self.rates)
        winners = [k for k, r in enumerate(self.rates) if r == lo]
        return winners[0] if len(winners) == 1 else -1

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["rates"] = list(self.rates)
        return d

    def replace(self, **overrides: Any) -> "Params":
        return make_params(self.to_dict() | overrides)


PARAMETERS: dict[str, dataclasses.Field] = {f.name: f for f in dataclasses.fields(Params)}
_DEFAULTS = {name: (f.default if f.default is not dataclasses.MISSING else f.default_factory())
             for name, f in PARAMETERS.items()}

ENVIRONMENTS: dict[str, tuple[float, ...]] = {
    "easy": (1 / 20000, 1 / 10000),
    "difficult": (1 / 20000, 1 / 15000),
}

# Algorithm layer: parameter defaults an algorithm brings (gammaswarm/algorithms.py).
ALGORITHM_DEFAULTS: dict[str, dict[str, Any]] = {n: a.defaults for n, a in ALGORITHMS.items()}

# Preset layer: readings of the paper's ambiguous rules. "literal" is SPEC.md section 2 as
# written; "paper" is the reading chosen by the reproduction study (docs/reproduction.md).
PRESETS: dict[str, dict[str, Any]] = {
    "literal": {},
    # Chosen by sweeping the [choice] parameters against the paper's claims
    # (docs/reproduction.md, sweeps/study_*.toml): full posterior instead of the 10-sample
    # window, adoption of the vote's winner, a 3x larger time scale for t_diss (the nest is
    # otherwise almost always empty), and t_diss from the opinion's interval.
    "paper": {"ci_window": 0, "vote_adopt": True, "time_scale": 3000.0, "diss_width": "opinion"},
}


def _type_name(f: dataclasses.Field) -> str:
    if f.metadata.get("kind") == "rates":
        return "list of floats"
    return {int: "int", float: "float", bool: "bool", str: "string"}.get(
        type(_DEFAULTS[f.name]), "value")


def _coerce(name: str, value: Any) -> Any:
    """Convert ``value`` to the type of parameter ``name`` or raise ConfigError."""
    f = PARAMETERS[name]
    meta = f.metadata
    default = _DEFAULTS[name]
    if meta.get("kind") == "rates":
        if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
            raise ConfigError(f"rates must be a list of numbers, got {value!r}")
        out = []
        for r in value:
            if isinstance(r, bool) or not isinstance(r, (int, float)):
                raise ConfigError(f"rates must be a list of numbers, got {value!r}")
            r = float(r)
            if not math.isfinite(r) or r <= 0:
                raise ConfigError(f"rates must be finite and > 0, got {r!r}")
            out.append(r)
        if len(out) < 2:
            raise ConfigError(f"rates needs at least two areas, got {len(out)}")
        return tuple(out)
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
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{name} must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{name} must be finite, got {value!r}")
    elif isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"{name} must be a string, got {value!r}")
        if meta["choices"] and value not in meta["choices"]:
            raise ConfigError(f"{name} must be one of {', '.join(meta['choices'])}; got {value!r}")
        return value
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None and (value < lo or (meta["lo_open"] and value == lo)):
        raise ConfigError(f"{name} must be {'>' if meta['lo_open'] else '>='} {lo}, got {value!r}")
    if hi is not None and (value > hi or (meta["hi_open"] and value == hi)):
        raise ConfigError(f"{name} must be {'<' if meta['hi_open'] else '<='} {hi}, got {value!r}")
    return value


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
    preset = values.get("preset", _DEFAULTS["preset"])
    algorithm = values.get("algorithm", _DEFAULTS["algorithm"])
    env = values.get("env")
    layered = dict(_DEFAULTS)
    layered.update(PRESETS[preset])
    layered.update(ALGORITHM_DEFAULTS[algorithm])
    if env is not None and env != "custom":
        layered["rates"] = ENVIRONMENTS[env]
    layered.update(values)
    if env is None:
        layered["env"] = next((n for n, r in ENVIRONMENTS.items() if tuple(r) == tuple(layered["rates"])),
                              "custom")
    elif env != "custom" and tuple(layered["rates"]) != tuple(ENVIRONMENTS[env]):
        layered["env"] = "custom"
    elif env == "custom" and "rates" not in values:
        raise ConfigError("env = custom needs explicit rates")
    layered["rates"] = tuple(layered["rates"])
    p = Params(**layered)
    if p.base_events_lo > p.base_events_hi:
        raise ConfigError(f"base_events_lo ({p.base_events_lo}) must not exceed base_events_hi "
                          f"({p.base_events_hi})")
    _check_rules(p)
    return p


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


def parse_value(text: str) -> Any:
    """Parse a command-line value as a TOML value (``[1e-4,2e-4]``, ``true``, ``0.5``);
    a bare word that is not TOML is taken as a string (``diss_width=opinion``)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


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
        rows.append((name, _type_name(f), str(default), f.metadata["help"]))
    return rows
