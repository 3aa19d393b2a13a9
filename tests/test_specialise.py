"""The run loop compiled per key (engine/specialise.py): which loop a run gets, that the
folding pass folds what it should and nothing else, and that a specialised loop gives
exactly the tables of the loop where nothing but the controller is folded."""

from __future__ import annotations

import sys
from collections import namedtuple
from pathlib import Path

import numpy as np
import pytest
from numba import njit

import gammaswarm as gs
from gammaswarm.algorithms import ALGORITHMS
from gammaswarm.engine import kernel, layout, loop_key, quantile
from gammaswarm.engine.failures import breakdown_schedule
from gammaswarm.engine.jit import step
from gammaswarm.engine.ref import local, ref
from gammaswarm.engine.numba_compat import Specialising
from gammaswarm.engine.specialise import GROUPS, folded, switches
from gammaswarm.params import ConfigError, make_params
from gammaswarm.seeding import rep_states, sense_states, world_states

sys.path.insert(0, str(Path(__file__).parent))
from scenarios import SCENARIOS  # noqa: E402

# ----- which loop ----------------------------------------------------------------------

EXTENSION_SETTINGS = [{}, dict(message_loss=0.2), dict(damage_prob=0.01), dict(failure_rate=1e-6),
                      dict(detect_prob=0.9), dict(false_alarm_rate=1e-4), dict(forget=0.01),
                      dict(rate_changes=[[100, 0.01, 0.02]]), dict(estimator="exposure"),
                      dict(separation_level=0.5), dict(skip_margin=0.1), dict(target_rule="info_gain"),
                      dict(share_rule="confidence"), dict(hazard="weibull", weibull_shape=2.0),
                      dict(explore_visits=2), dict(feedback_prob=0.5), dict(feedback_delay=100)]


@pytest.mark.parametrize("over", EXTENSION_SETTINGS, ids=lambda o: ",".join(o) or "defaults")
def test_loop_key_is_the_kernel_params_switches(over):
    """engine.loop_key memoises on a few Params fields: it must agree with the key of the
    full KernelParams for every algorithm, scenario and extension."""
    checked = 0
    for name, sc in SCENARIOS.items():
        for alg in ALGORITHMS:
            try:
                p = make_params(sc | {"algorithm": alg} | over)
            except ConfigError:  # e.g. skip_margin with the baseline
                continue
            assert loop_key(p) == switches(layout.kernel_params(p, rec_samples=False)), (name, alg)
            checked += 1
    assert checked >= 50


def test_the_paper_algorithms_need_three_loops():
    keys = {alg: loop_key(make_params(algorithm=alg)) for alg in ALGORITHMS}
    assert keys["dmmd"] == keys["dmmd_high_prior"] == (1, True, True, True, True)
    assert keys["baseline"] == (0, True, True, True, True)
    for alg in ("dmmd_sharing", "dmmd_sharing_weighted", "dmmd_info_gain", "dmmd_skip"):
        assert keys[alg] == (1, False, True, True, True), alg
    # any extension switched on keeps its whole group a runtime value, whatever its value
    assert loop_key(make_params(algorithm="dmmd", message_loss=0.1)) == (1, True, False, True, True)
    assert loop_key(make_params(algorithm="dmmd", message_loss=0.7)) == (1, True, False, True, True)
    # a Weibull world is a value of the gap draw, not a switch: same loop as Poisson
    assert loop_key(make_params(algorithm="dmmd", hazard="weibull", weibull_shape=0.5)) == (1, True, True, True, True)
    # exploration and feedback: one group (issue 22), any of its switches, any value
    assert keys["dmmd_explore"] == (1, True, True, False, True)
    for over in (dict(feedback_prob=0.5), dict(feedback_delay=10), dict(feedback_delay=10**6)):
        assert loop_key(make_params(algorithm="dmmd", **over)) == (1, True, True, False, True), over
    assert loop_key(make_params(algorithm="baseline", feedback_prob=0.9)) == (0, True, True, False, True)
    # composite options (issue 23): paths switch the composite group on, even one per area
    assert loop_key(make_params(algorithm="dmmd", paths=[[0], [1]])) == (1, True, True, True, False)
    assert loop_key(make_params(algorithm="baseline", rates=[.01, .02, .03], paths=[[0, 1], [2]])) == \
        (0, True, True, True, False)


def test_folded_constants_are_the_off_values():
    assert folded((1, False, False, False, False)) == {"controller": 1}
    f = folded((0, True, True, True, True))
    assert f["controller"] == 0 and f["sharing"] is False and f["detect_prob"] == 1.0
    assert f["explore_visits"] == 0 and f["feedback"] is False and f["feedback_delay"] == 0
    assert f["paths_on"] is False
    assert set(f) == {"controller"} | {n for fields in GROUPS.values() for n, _ in fields}


def test_a_key_that_folds_other_values_is_refused():
    kp = layout.kernel_params(make_params(algorithm="dmmd", message_loss=0.3), rec_samples=False)
    with pytest.raises(ValueError, match="message_loss"):
        kernel.loop_for(kp, (1, True, True, True, True))
    with pytest.raises(ValueError, match="controller"):
        kernel.loop_for(kp, (0, False, False, False, False))
    kp = layout.kernel_params(make_params(algorithm="dmmd", feedback_delay=5), rec_samples=False)
    with pytest.raises(ValueError, match="feedback_delay"):
        kernel.loop_for(kp, (1, True, True, True, True))


# ----- the folding pass on a toy loop ---------------------------------------------------

Toy = namedtuple("Toy", ["controller", "sharing", "message_loss", "n_areas"])


@step
def _toy_step(kp):
    # a sub-step reads switches of its own: folded before the loop inlines it
    if kp.sharing:
        return 10
    return 20


def _toy(SWITCHES):
    """Entered as the run loop is (kernel._enter): handed a reference, it reads its own copy."""
    def toy(kp_):
        SWITCHES  # noqa: B018
        kp = local(kp_)
        x = 1 if kp.controller == 0 else 2
        if kp.message_loss > 0.0:
            x += 100
        return x + _toy_step(kp) + kp.n_areas
    loop = njit(toy, _nrt=False, pipeline_class=Specialising)

    @njit(_nrt=False)
    def enter(kp):
        return loop(ref(kp))
    return enter


def test_fold_switches_replaces_reads_by_the_keys_constants():
    """A kp that disagrees with the key shows what was folded: folded fields answer with
    the key's constants, the others (n_areas, and every field of a group left on) with
    the tuple's own values."""
    lying = Toy(controller=0, sharing=True, message_loss=0.5, n_areas=3)
    # nothing but the controller folded: the tuple's values decide
    assert _toy((1, False, False))(lying) == 2 + 100 + 10 + 3
    # both groups folded at their off values (sharing False, message_loss 0.0)
    assert _toy((1, True, True))(lying) == 2 + 20 + 3
    assert _toy((0, True, True))(lying) == 1 + 20 + 3
    # only the rules group (sharing) folded
    assert _toy((1, True, False))(lying) == 2 + 100 + 20 + 3


def test_the_inliner_copies_a_prepared_sub_step_once(monkeypatch):
    """numba_compat._copied_once relies on Numba's InlineWorker.inline_ir deep-copying the
    callee twice (the second copy dropped by the pass): with the installed Numba every
    block copied for real is copied a second time, and that copy is the block itself. If
    Numba stops making the second copy, this fails (and the loops would still be right:
    the blocks are plain again after each inline)."""
    from gammaswarm.engine import numba_compat as sp

    seen = {"real": 0, "same": 0}
    real, same = sp._Prepared.__deepcopy__, sp._Copy.__deepcopy__

    def counted(name, f):
        def copy(self, memo):
            seen[name] += 1
            return f(self, memo)
        return copy

    monkeypatch.setattr(sp._Prepared, "__deepcopy__", counted("real", real))
    monkeypatch.setattr(sp._Copy, "__deepcopy__", counted("same", same))
    lying = Toy(controller=0, sharing=True, message_loss=0.5, n_areas=3)
    assert _toy((1, False, False))(lying) == 2 + 100 + 10 + 3  # compiled afresh, inlining _toy_step
    assert seen["real"] > 0 and seen["same"] == seen["real"], seen
    assert not sp._COPIES


# ----- specialised loops compute what the general loop computes -------------------------

def _buffers(p, reps, seed):
    streams = (rep_states(seed, 0, 0, reps), world_states(seed, 0, reps, p.n_areas),
               sense_states(seed, 0, 0, reps))
    st = layout.allocate_state(p, reps, *streams)
    out = layout.allocate_output(p, reps, 0)
    risk = (np.zeros((reps, 4), np.uint64), *breakdown_schedule(p, seed, 0, reps))
    rk = layout.allocate_risk(p, reps, risk)
    return st, out, rk


@pytest.mark.parametrize("name,alg", [("dmmd_easy", "dmmd"), ("sharing_difficult", "dmmd_sharing"),
                                      ("baseline_easy", "baseline")])
def test_specialised_loop_gives_the_general_loops_buffers(name, alg):
    """Bit for bit, every state and output buffer: the run's own loop against its
    controller's loop with every group a runtime value (the baseline has no rules, so
    its rules group is always folded: that loop is the one runs with extensions use)."""
    p = make_params(SCENARIOS[name] | {"algorithm": alg, "max_ticks": 30_000})
    kp = layout.kernel_params(p, rec_samples=False)
    tab = quantile.run_tables(p.ci_level, p.separation_level)
    reps = 6
    runs = []
    general = (kp.controller, kp.controller == 0, False)
    for key in (switches(kp), general):
        st, out, rk = _buffers(p, reps, seed=4)
        kernel.loop_for(kp, key)(np.arange(reps, dtype=np.int64), kp, tab, st, out, rk)
        runs.append((st, out, rk))
    (s1, o1, r1), (s2, o2, r2) = runs
    assert switches(kp) != general
    for a, b in ((s1, s2), (o1, o2), (r1, r2)):
        for f in a._fields:
            x, y = getattr(a, f), getattr(b, f)
            assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), f  # baseline: a, b NaN
    assert o1.n_changes.sum() > 100  # the runs did something


def test_a_run_uses_and_caches_its_own_loop():
    gs.simulate(algorithm="dmmd_high_prior", reps=1, max_ticks=1_000)
    kp = layout.kernel_params(make_params(algorithm="dmmd_high_prior"), rec_samples=False)
    assert kernel.loop_for(kp).compiled
    assert gs.engine.kernel_cached([switches(kp)])


def test_cold_steps_are_compiled_once_for_every_loop(tmp_path):
    """The rarely run steps (jit.cold) are leaves, not inlined: the baseline's loop and
    dmmd's call the same single compilation of each, taking the loops' argument
    references (a loop's own copies would escape into them, ref.py). A fresh Numba cache,
    in another process: a loop loaded from the cache brings its leaves' machine code
    with it, and compiles none of them."""
    import json
    import os
    import subprocess

    script = (
        "import json, gammaswarm as gs\n"
        "from gammaswarm.engine import baseline, dmmd, failures, recording, world\n"
        "for alg in ('baseline', 'dmmd'):\n"
        "    gs.simulate(algorithm=alg, reps=1, max_ticks=2_000, termination='none')\n"
        "cold = (recording.write_row, recording.terminated, world.init, failures.next_breakdown,\n"
        "        dmmd.start, baseline.start)\n"
        "print(json.dumps({f.py_func.__module__ + '.' + f.py_func.__name__:\n"
        "                  [[str(t) for t in sig] for sig in f.overloads] for f in cold}))\n")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    r = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    sigs = json.loads(r.stdout.strip().splitlines()[-1])
    for name, compiled in sigs.items():
        assert len(compiled) == 1, (name, compiled)
        assert any("TupleRef" in t for t in compiled[0]), (name, compiled[0])


def test_loop_switches_are_declared_on_the_parameters_and_off_by_default():
    """GROUPS, the controller and engine._LOOP_FIELDS are made from the ``loop`` and ``off``
    metadata of params.py (parameters._switches): off is the default (a follower: off while
    it follows), so a default run is folded like the paper's."""
    from gammaswarm.engine import _LOOP_FIELDS
    from gammaswarm.params import LOOPS, PARAMETERS

    loops = {n: f.metadata for n, f in PARAMETERS.items() if f.metadata["loop"]}
    for name, meta in loops.items():
        assert meta["loop"] in LOOPS, name
        if meta["off"] is None:
            assert meta["follows"], name
        else:
            assert meta["off"] == PARAMETERS[name].default, name
    assert list(GROUPS) == [k for k in LOOPS if k != "controller"]
    assert set(loops) <= set(_LOOP_FIELDS)
    assert loop_key(make_params({})) == (1, True, True, True, True)
    # each switch's off value has the type of the value it is compared with in the loop
    kp = layout.kernel_params(make_params({}), rec_samples=False)
    for fields in GROUPS.values():
        for name, off in fields:
            assert type(off) is type(getattr(kp, name)) and off == getattr(kp, name), name
