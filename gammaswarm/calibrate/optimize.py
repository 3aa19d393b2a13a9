"""A best point by Optuna's TPE sampler, in rounds of ``batch`` asks.

Every round asks Optuna for ``batch`` parameter sets (``constant_liar`` spreads the sets
of one round apart), simulates them as one batch, and tells Optuna their distances. The
sampler is seeded from the spec's seed, and every set is simulated with the spec's seed
and the same robot streams (common random numbers: two sets differ by their parameters,
not by their luck, which is what a search needs), so the same spec gives the same
trials whatever the number of workers, and a rerun replays them from the cache.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .spec import CalibrationSpec

__all__ = ["run_optimize", "OptimizeResult", "import_optuna"]


@dataclass
class OptimizeResult:
    values: list          # parameter dicts of every trial, in order
    distances: np.ndarray
    simulated: np.ndarray  # [trials, n_targets]
    best: int
    history: list = field(default_factory=list)


def import_optuna():
    from ..params import ConfigError

    try:
        import optuna
    except ImportError:
        raise ConfigError('method = "optimize" needs Optuna: pip install -e ".[calibrate]"') from None
    return optuna


def run_optimize(spec: CalibrationSpec, simulate, progress=None) -> OptimizeResult:
    optuna = import_optuna()
    import warnings

    optuna.logging.set_verbosity(optuna.logging.ERROR)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # multivariate / constant_liar are "experimental"
        sampler = optuna.samplers.TPESampler(seed=spec.seed, multivariate=True, constant_liar=True,
                                             n_startup_trials=min(10, spec.budget))
    study = optuna.create_study(direction="minimize", sampler=sampler)
    dists = [optuna.distributions.CategoricalDistribution(list(p.choices)) if p.kind == "choice"
             else optuna.distributions.IntDistribution(int(p.low), int(p.high), log=p.log)
             if p.kind == "int" else optuna.distributions.FloatDistribution(p.low, p.high, log=p.log)
             for p in spec.parameters]
    space = dict(zip(spec.names, dists))
    values, distances, sims, history = [], [], [], []
    from .evaluate import distance

    done = 0
    for r in range(spec.rounds):
        n = min(spec.batch, spec.budget - done)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            trials = [study.ask(space) for _ in range(n)]
        batch = [{name: t.params[name] for name in spec.names} for t in trials]
        sim = simulate(batch, [spec.seed] * n)
        d = distance(spec, sim)
        for t, di in zip(trials, d):
            study.tell(t, float(di) if math.isfinite(di) else 1e300)
        for i in range(n):
            history.append({"generation": r, "index": i, **batch[i], "distance": float(d[i]),
                            "seed": spec.seed,
                            **{f"sim_{t.name}": float(sim[i, k]) for k, t in enumerate(spec.targets)}})
        values += batch
        distances += list(d)
        sims.append(sim)
        done += n
        if progress:
            progress(r, spec.rounds, float(np.min(distances)), None)
    distances = np.array(distances)
    best = int(np.argmin(distances))  # first of the smallest: deterministic
    return OptimizeResult(values=values, distances=distances, simulated=np.vstack(sims), best=best,
                          history=history)
