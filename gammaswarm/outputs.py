"""What a run records, declared once.

A per-run number passes through three forms: a buffer of the engine's ``Output``
(``[R]``, one slot per repetition, engine/layout.py), a field of ``result.RepRecord``
(the same name; the reference twin fills it too) and a column of the runs table
(gammaswarm/result.py). :data:`RUN_OUTPUTS` declares the buffers and their records,
:data:`RUN_COLUMNS` the runs table's columns after the parameters, in their order; the
engine's buffers, its records, the table and the contract test
(tests/test_contract.py) are made from them, and tests/test_outputs.py holds
``RepRecord`` and docs/model.md ("What is recorded") to them.

A new per-run output (docs/contributing.md, "An output column"): a row of
:data:`RUN_OUTPUTS`, its field in ``RepRecord``, a row of :data:`RUN_COLUMNS` (with
``source`` the output's name when the column is the number itself), the sub-step that
writes it and the twin's value.

This module imports nothing heavy: the engine reads it without pandas.
"""

from __future__ import annotations

from typing import NamedTuple

from .codes import NO_TICK


class RunOutput(NamedTuple):
    """A number per repetition: the engine's ``Output.<name>`` buffer, started at
    ``fill``, and the record's ``RepRecord.<name>``."""

    name: str
    dtype: str          # numpy dtype of the buffer: "int64" or "float64"
    fill: int | float   # its value before the run
    help: str


#: the engine's per-repetition buffers, in the order of layout.Output
RUN_OUTPUTS = (
    RunOutput("end_tick", "int64", 0, "tick the run ended (max_ticks after a timeout)"),
    RunOutput("reason", "int64", 0, "why it ended: a code of codes.REASONS"),
    RunOutput("events_observed", "int64", 0, "events perceived, summed over robots"),
    RunOutput("events_exposed", "int64", 0, "real events robots were measuring during, summed over robots"),
    RunOutput("all_decided_tick", "int64", NO_TICK, "first tick no robot was undecided (NO_TICK: never)"),
    RunOutput("sum_t_obs", "float64", 0.0, "sum of every t_obs fixed on entering Measuring"),
    RunOutput("n_t_obs", "int64", 0, "how many"),
    RunOutput("sum_t_diss", "float64", 0.0, "sum of every t_diss computed on entering Nesting"),
    RunOutput("n_t_diss", "int64", 0, "how many"),
    RunOutput("n_changes", "int64", 0, "state changes (timers and perceived events): the "
              "benchmarks' unit of work; the engine's only"),
)


class RunColumn(NamedTuple):
    """A column of the runs table (``<name>_<k>``, one per area, if ``per_area``; one per
    option, if ``per_option``: the paths under ``paths``, else the areas)."""

    name: str
    dtype: str          # pandas dtype: "int64", "Int64" (null where the source is < 0),
    #                     "float64" or "str" (pandas' string dtype: object before pandas 3)
    help: str
    per_area: bool = False
    source: str = ""    # the RunOutput (or RepRecord field) it is; "": computed in result.py
    per_option: bool = False


#: the runs table's columns after the parameters (result.param_columns), in order
RUN_COLUMNS = (
    RunColumn("end_tick", "int64", "tick the run ended", source="end_tick"),
    RunColumn("reason", "str", "consensus, opinion, timeout (max_ticks reached) or extinct"),
    RunColumn("correct_area", "int64", "the safest option (area, or path under paths) under the rates in "
              "force at the end (-1: a tie)"),
    RunColumn("correct_area_initial", "int64", "the safest option under the rates at tick 0"),
    RunColumn("last_change_tick", "Int64", "tick of the last rate change by the end (null: none)"),
    RunColumn("accuracy", "float64", "fraction of the survivors whose opinion is correct_area"),
    RunColumn("frac_undecided", "float64", "fraction of the survivors undecided"),
    RunColumn("frac", "float64", "fraction of the survivors of each opinion (per option)", per_option=True),
    RunColumn("events_observed", "int64", "events perceived, summed over robots", source="events_observed"),
    RunColumn("events_exposed", "int64", "real events robots were measuring during",
              source="events_exposed"),
    RunColumn("visits", "int64", "visits completed per area, summed over robots", per_area=True),
    RunColumn("samples", "int64", "samples taken per area, summed over robots", per_area=True),
    RunColumn("option_visits", "int64", "visits completed per option (a path's once its last segment is "
              "measured), summed over robots; without paths the same as visits", per_option=True),
    RunColumn("all_decided_tick", "Int64", "first tick no robot was undecided (null: never)",
              source="all_decided_tick"),
    RunColumn("mean_t_obs", "float64", "mean t_obs (sum_t_obs / n_t_obs)"),
    RunColumn("mean_t_diss", "float64", "mean t_diss (sum_t_diss / n_t_diss; NaN: none)"),
    RunColumn("robots_lost", "int64", "robots destroyed by the end", source="n_lost"),
    RunColumn("first_loss_tick", "Int64", "tick of the first loss (null: none)", source="first_loss_tick"),
    RunColumn("visits_skipped", "int64", "visits skipped (skip_margin)", source="skipped_visits"),
    RunColumn("feedback_lost", "int64", "measurements lost (feedback_prob)", source="feedback_lost"),
    RunColumn("feedback_pending", "int64", "measurements still pending at the end, never applied "
              "(feedback_delay)", source="feedback_pending"),
)


def run_column_names(n_areas: int, n_options: int | None = None) -> list[str]:
    """The names of :data:`RUN_COLUMNS` for ``n_areas`` areas and ``n_options`` options
    (default: the areas), in order."""
    n_options = n_areas if n_options is None else n_options
    names = []
    for c in RUN_COLUMNS:
        n = n_areas if c.per_area else n_options if c.per_option else 0
        names += [f"{c.name}_{k}" for k in range(n)] if n else [c.name]
    return names
