"""Each per-run output is declared once (gammaswarm/outputs.py): the engine's buffers,
the records both implementations hand over, the runs table's columns and their
documentation follow the declaration."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np

from gammaswarm.engine import layout
from gammaswarm.outputs import RUN_COLUMNS, RUN_OUTPUTS, run_column_names
from gammaswarm.params import make_params
from gammaswarm.result import RepRecord

DOCS = Path(__file__).parent.parent / "docs" / "model.md"


def test_every_output_is_an_engine_buffer_of_its_dtype():
    p = make_params({})
    out = layout.allocate_output(p, 3, 0)
    assert list(out._fields[:len(RUN_OUTPUTS)]) == [o.name for o in RUN_OUTPUTS]
    for o in RUN_OUTPUTS:
        buf = getattr(out, o.name)
        assert buf.shape == (3,) and buf.dtype == np.dtype(o.dtype) and (buf == o.fill).all(), o.name


def test_every_output_and_column_source_is_a_record_field():
    fields = {f.name: f for f in dataclasses.fields(RepRecord)}
    for o in RUN_OUTPUTS:
        assert o.name in fields, o.name
        assert (int if o.dtype == "int64" else float).__name__ in str(fields[o.name].type), o.name
    for c in RUN_COLUMNS:
        assert not c.source or c.source in fields, c.name


def test_every_run_column_is_documented():
    text = DOCS.read_text()
    section = text[text.index("## What is recorded"):]
    section = section[:section.index("\n## ", 3)]
    documented = set(re.findall(r"`([a-z_]+?)(?:_<[kj]>)?`", section))
    missing = [c.name for c in RUN_COLUMNS if c.name not in documented]
    assert not missing, f"docs/model.md, 'What is recorded', does not list {missing}"


def test_column_names_per_area():
    names = run_column_names(3)
    assert names.index("frac_0") < names.index("frac_2") < names.index("events_observed")
    per = sum(c.per_area or c.per_option for c in RUN_COLUMNS)
    assert len(names) == len(set(names)) == len(RUN_COLUMNS) + per * 2
    # paths: per-area columns per segment, per-option columns per path
    names = run_column_names(4, 9)
    assert "visits_3" in names and "visits_4" not in names and "frac_8" in names and "option_visits_8" in names
