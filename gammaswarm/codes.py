"""The integer codes of the engine, declared once.

A parameter that takes one of several names (``estimator = "exposure"``) reaches the
compiled kernel as an integer code; a few things the kernel records or keeps in its state
are codes too (why a run ended, a robot's phase). Each code is a module-level ``int``
here, and each parameter's name -> code map is built from them:

* a parameter of ``gammaswarm/params.py`` names its map (``_p(.., codes=codes.HAZARDS)``):
  the map's names are its choices, in the map's order (``--help`` lists them so), and
  ``gammaswarm/engine/parameters.py`` hands the kernel the value's code;
* the engine's sub-steps compare with the constants (``kp.estimator == codes.EXPOSURE``):
  Numba freezes a module's ``int`` as a constant, so a named code compiles to exactly the
  code of the bare number, and ``engine/specialise.FoldSwitches`` folds a comparison of a
  folded switch with it;
* ``gammaswarm/result.py`` names the reasons by :data:`REASONS`.

This module imports nothing, so that ``params.py`` can read it without importing the
engine (whose package imports ``params.py`` and Numba).

A new choice of an existing parameter is a constant and an entry of its map here, and
its branch in the engine (docs/contributing.md).
"""

# ----- parameter codes: name -> code, in the order the names are listed ----------------

#: the controller of an algorithm (gammaswarm/algorithms.py ``Algorithm.controller``)
BASELINE, DMMD = 0, 1
CONTROLLERS = {"baseline": BASELINE, "dmmd": DMMD}

#: ``hazard``: the gaps of each area's event process (engine/world.py)
POISSON, WEIBULL = 0, 1
HAZARDS = {"poisson": POISSON, "weibull": WEIBULL}

#: ``estimator``: the belief update (engine/sensing.py, dmmd.py)
INTERARRIVAL, EXPOSURE = 0, 1
ESTIMATORS = {"interarrival": INTERARRIVAL, "exposure": EXPOSURE}

#: ``diss_width``: the interval width t_diss is computed from (engine/belief.py)
DISS_MAX, DISS_OPINION = 0, 1
DISS_WIDTHS = {"max": DISS_MAX, "opinion": DISS_OPINION}

#: ``adopt_rule``: what a belief change does to an opinion adopted from a vote
#: (engine/adoption.py)
BELIEF_CHANGE, STICKY = 0, 1
ADOPT_RULES = {"belief_change": BELIEF_CHANGE, "sticky": STICKY}

#: ``share_rule``: how an arriving robot averages the nest's beliefs (engine/nest.py,
#: engine/sharing.py)
MEAN, CONFIDENCE = 0, 1
SHARE_RULES = {"mean": MEAN, "confidence": CONFIDENCE}

#: ``target_rule``: where an undecided or tied robot goes (engine/info_gain.py)
VOTE, INFO_GAIN = 0, 1
TARGET_RULES = {"vote": VOTE, "info_gain": INFO_GAIN}

#: ``base_timer``: the baseline's observation timer, one for all areas or one per area
#: (engine/baseline.py)
TIMER_SHARED, TIMER_PER_AREA = 0, 1
BASE_TIMERS = {"shared": TIMER_SHARED, "per_area": TIMER_PER_AREA}

#: ``base_rule``: the baseline's events rule, over the last visits to any area or per area
RULE_POOLED, RULE_PER_AREA = 0, 1
BASE_RULES = {"pooled": RULE_POOLED, "per_area": RULE_PER_AREA}

#: ``termination``: when a run stops (engine/recording.py)
STOP_CONSENSUS, STOP_OPINION, STOP_NONE = 0, 1, 2
TERMINATIONS = {"consensus": STOP_CONSENSUS, "opinion": STOP_OPINION, "none": STOP_NONE}

# ----- what the engine records ------------------------------------------------------------

#: why a run ended (``Output.reason``; the runs table's ``reason`` column names it)
CONSENSUS, OPINION, TIMEOUT, EXTINCT = 0, 1, 2, 3
REASONS = {"consensus": CONSENSUS, "opinion": OPINION, "timeout": TIMEOUT, "extinct": EXTINCT}
#: recording.terminated: the run goes on
RUNNING = -1

# ----- the engine's state -------------------------------------------------------------------

#: a robot's phase (``State.phase``): the state a robot's timer ends (engine/heap.py packs it
#: into 2 bits of a timer key; docs/model.md, "Order within a tick")
NESTING, MEASURING, LEAVING, RETURNING = 0, 1, 2, 3
#: the phase of a destroyed robot (engine/failures.py; no timer key carries it)
LOST = 4
#: the trace's "phase" of a world event's row (engine.trace_rows); the trace names them all
EVENT_ROW = 5
TRACE_PHASES = {"nesting": NESTING, "measuring": MEASURING, "leaving": LEAVING,
                "returning": RETURNING, "lost": LOST, "event": EVENT_ROW}

#: a robot's opinion when it has none (``State.opinion``, ``State.bcast``); an opinion is
#: an area's index otherwise, so the engine tests ``op >= 0`` for "decided"
UNDECIDED = -1

#: where an opinion came from (``State.op_src``; engine/adoption.py)
FROM_SEPARATION, FROM_VOTE = 0, 1

#: the "area" of a false alarm among the run loop's events (engine/kernel.py)
FALSE_ALARM = -2
#: the "area" a loss is handed for a scheduled breakdown (engine/failures.py ``lose``)
BREAKDOWN = -1
#: the area of no pending world event (engine/world.py), of a nesting robot's or a loss's
#: trace row
NO_AREA = -1
#: the robot of a world event's trace row (engine/__init__.py trace_rows)
NO_ROBOT = -1
#: a tick not reached yet or never (``Output.all_decided_tick``, ``Risk.lost_tick``, ..)
NO_TICK = -1
#: no pending measurement due (engine/feedback.py ``next_due``)
NO_SLOT = -1

#: columns of ``Risk.n`` (engine/layout.py): robots alive, breakdowns before max_ticks,
#: index of the next one
ALIVE, N_FAIL, NEXT_FAIL = 0, 1, 2
#: columns of ``Risk.out``: first tick a robot was lost (NO_TICK: none), visits skipped
FIRST_LOSS, SKIPS = 0, 1
