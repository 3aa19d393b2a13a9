"""ABC-SMC (population Monte Carlo ABC) on NumPy, in whole generations.

Generation 0 draws ``batch`` parameter sets from the prior, simulates them and keeps the
``population`` closest (rejection ABC at the tolerance that keeps that many).
Generation t >= 1 draws ``batch`` sets from the previous population: an ancestor by
weight, then a perturbation: each numeric parameter by a normal kernel on its own scale
(log where ``log``), truncated to the prior's range, with twice the population's
weighted variance (Beaumont et al. 2009); each choice kept with probability 0.8, else
another choice uniformly. It simulates them and keeps the ``population`` closest, so the
tolerance ``eps_t`` is the ``acceptance`` quantile of the generation's distances. A kept
set's weight is the prior density over the proposal density (the mixture of the
truncated kernels around every ancestor), normalised.

A generation is simulated as one batch of independent evaluations, so the workers are
busy together and the result does not depend on how many there are; every random draw
comes from ``SeedSequence(seed, spawn_key=(STREAM, generation))`` and every simulation's
seed from ``(seed, generation, index)``: the same spec gives the same samples, and a
rerun replays the draws and finds every simulation in the cache.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.special import ndtr

from .spec import CalibrationSpec, FittedParameter

__all__ = ["Space", "run_abc", "AbcResult", "P_MOVE"]

STREAM = 0xABC5
P_MOVE = 0.2   # probability that a choice parameter moves to another choice
KERNEL_SCALE = 2.0  # kernel variance / the population's weighted variance (Beaumont et al. 2009)


class Space:
    """The fitted parameters as latent coordinates: numeric ones on their sampling scale
    (log for ``log``; integers continuous over [low - 1/2, high + 1/2] and rounded),
    choices as indices."""

    def __init__(self, params: tuple[FittedParameter, ...]):
        self.params = params
        self.numeric = [p for p in params if p.kind != "choice"]
        self.choice = [p for p in params if p.kind == "choice"]
        lo, hi = [], []
        for p in self.numeric:
            a, b = (p.low - 0.5, p.high + 0.5) if p.kind == "int" else (p.low, p.high)
            if p.log:
                a, b = np.log(a), np.log(b)
            lo.append(a)
            hi.append(b)
        self.lo = np.array(lo, dtype=float)
        self.hi = np.array(hi, dtype=float)
        self.n_choices = np.array([len(p.choices) for p in self.choice], dtype=int)

    def prior(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        x = rng.uniform(self.lo, self.hi, size=(n, len(self.numeric)))
        c = np.column_stack([rng.integers(0, m, size=n) for m in self.n_choices]) if self.choice \
            else np.zeros((n, 0), dtype=int)
        return x, c

    def values(self, x: np.ndarray, c: np.ndarray) -> list[dict]:
        """Parameter dicts, in the file's order of parameters."""
        out = []
        for xi, ci in zip(x, c):
            d = {}
            for k, p in enumerate(self.numeric):
                v = float(np.exp(xi[k])) if p.log else float(xi[k])
                if p.kind == "int":
                    v = int(min(max(round(v), p.low), p.high))
                else:
                    v = min(max(v, p.low), p.high)
                d[p.name] = v
            for k, p in enumerate(self.choice):
                d[p.name] = p.choices[int(ci[k])]
            out.append({p.name: d[p.name] for p in self.params})
        return out


@dataclass
class AbcResult:
    x: np.ndarray                 # final population, latent numeric coordinates
    c: np.ndarray                 # final population, choice indices
    weights: np.ndarray
    distances: np.ndarray
    simulated: np.ndarray         # [population, n_targets]
    values: list                  # parameter dicts of the final population
    history: list = field(default_factory=list)      # per evaluated set: dict
    generations: list = field(default_factory=list)  # per generation: eps, ess, ...


def _sample_truncnorm(rng, mean, sd, lo, hi):
    """Normal(mean, sd) truncated to [lo, hi] per element, by inversion."""
    a, b = ndtr((lo - mean) / sd), ndtr((hi - mean) / sd)
    u = rng.uniform(size=mean.shape)
    from scipy.special import ndtri

    p = a + u * (b - a)
    p = np.clip(p, 1e-300, 1 - 1e-16)
    return np.clip(mean + sd * ndtri(p), lo, hi)


def _kernel_density(space: Space, x, c, X, C, w, sd):
    """Proposal density of each new point (x[i], c[i]) under the mixture of truncated
    kernels around the ancestors (X[j], C[j]) with weights w (up to a constant factor
    common to all points)."""
    n = len(x)
    dens = np.zeros(n)
    if len(space.numeric):
        mass = np.prod(ndtr((space.hi - X) / sd) - ndtr((space.lo - X) / sd), axis=1)  # [N]
    else:
        mass = np.ones(len(X))
    for i in range(n):
        k = np.ones(len(X))
        if len(space.numeric):
            z = (x[i] - X) / sd
            k = np.exp(-0.5 * (z ** 2).sum(axis=1)) / mass
        for d, m in enumerate(space.n_choices):
            same = C[:, d] == c[i, d]
            k = k * np.where(same, 1 - P_MOVE, P_MOVE / (m - 1))
        dens[i] = np.dot(w, k)
    return dens


def run_abc(spec: CalibrationSpec, simulate, progress=None) -> AbcResult:
    """``simulate(value_dicts, seeds) -> [n, n_targets]`` runs a generation's sets."""
    from .evaluate import distance

    space = Space(spec.parameters)
    N, B, G = spec.population, spec.batch, spec.rounds
    history: list = []
    gens: list = []
    X = C = w = None
    for g in range(G):
        rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(STREAM, g)))
        if g == 0:
            x, c = space.prior(rng, B)
            imp = np.ones(B)
            sd = None
        else:
            sd = np.sqrt(KERNEL_SCALE * _weighted_var(X, w))
            floor = 1e-6 * (space.hi - space.lo)
            sd = np.maximum(sd, floor)
            anc = rng.choice(len(w), size=B, p=w)
            if len(space.numeric):
                x = _sample_truncnorm(rng, X[anc], np.broadcast_to(sd, X[anc].shape),
                                      space.lo, space.hi)
            else:
                x = np.zeros((B, 0))
            c = C[anc].copy()
            for d, m in enumerate(space.n_choices):
                move = rng.uniform(size=B) < P_MOVE
                shift = rng.integers(1, m, size=B)
                c[:, d] = np.where(move, (c[:, d] + shift) % m, c[:, d])
            imp = 1.0 / _kernel_density(space, x, c, X, C, w, sd)
        values = space.values(x, c)
        seeds = [_seed(spec.seed, g, i) for i in range(B)]
        sim = simulate(values, seeds)
        d = distance(spec, sim)
        keep = np.argsort(d, kind="stable")[:N]
        eps = float(d[keep[-1]])
        kept = np.zeros(B, dtype=bool)
        kept[keep] = True
        wk = imp[keep]
        wk = wk / wk.sum()
        ess = float(1.0 / np.sum(wk ** 2))
        for i in range(B):
            history.append({"generation": g, "index": i, **values[i], "distance": float(d[i]),
                            "kept": bool(kept[i]), "seed": seeds[i],
                            **{f"sim_{t.name}": float(sim[i, k]) for k, t in enumerate(spec.targets)}})
        gens.append({"generation": g, "eps": eps, "ess": ess, "sets": B,
                     "median_distance": float(np.median(d[keep]))})
        if progress:
            progress(g, G, eps, ess)
        X, C, w = x[keep], c[keep], wk
        D, S, V = d[keep], sim[keep], [values[i] for i in keep]
    return AbcResult(x=X, c=C, weights=w, distances=D, simulated=S, values=V, history=history,
                     generations=gens)


def _weighted_var(X: np.ndarray, w: np.ndarray) -> np.ndarray:
    if X.shape[1] == 0:
        return np.zeros(0)
    mean = w @ X
    return w @ (X - mean) ** 2


def _seed(seed: int, generation: int, index: int) -> int:
    """The simulation seed of set ``index`` of ``generation``: independent of every other."""
    s = np.random.SeedSequence(seed, spawn_key=(STREAM, generation, index)).generate_state(2, np.uint32)
    return int(s[0]) << 31 | int(s[1]) >> 1
