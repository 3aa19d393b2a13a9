"""A task's tables in the sweep's schema, as Arrow tables built straight from the engine's
records: no pandas DataFrame on the way (issue 24).

``gammaswarm.simulate`` hands users pandas tables (``result.build_result``); a sweep
writes Arrow tables in its own schema (``dataset.conform_table``: per-area columns padded
with nulls to the sweep's most areas, nullable integers there, one string type, the
design's columns after ``rep``). Going through pandas cost a small task more than its
runs, and pandas alone ~40 MiB in every process of a sweep. :func:`task_tables` builds
the same tables column by column from the :class:`~gammaswarm.result.RepRecord` list,
with the schema metadata pyarrow's ``from_pandas`` would write (so ``pandas.read_parquet``
gives back the same dtypes): the columns, their order, types, nulls and that metadata
are those of ``conform_arrow(build_result(...).<table>, ...)``, which
``tests/test_sweep_run.py`` checks table by table, for every scenario of
``tests/scenarios.py``. A change to the tables of ``result.py`` needs its twin here.
"""

from __future__ import annotations

import json
import re
from functools import lru_cache

import numpy as np
import pyarrow as pa

from ..result import TRACE_PHASES, param_columns, record_parts, robots_lost_tick, run_column_values, run_id

__all__ = ["task_tables"]

_FAMILY = re.compile(r"^(.+)_(\d+)$")

# a column's kind: its pandas dtype before the sweep's schema is applied
INT, NULLABLE, FLOAT, BOOL, STR = "int64", "Int64", "float64", "bool", "string"
_ARROW = {INT: pa.int64(), NULLABLE: pa.int64(), FLOAT: pa.float64(), BOOL: pa.bool_(), STR: pa.large_string()}


def _kind_of(value) -> str:
    """The kind pandas gives a column of ``value`` repeated (``dataset._kind_of``)."""
    if isinstance(value, (bool, np.bool_)):
        return BOOL
    if isinstance(value, (int, np.integer)):
        return INT
    if isinstance(value, (float, np.floating)):
        return FLOAT
    return STR


# Arrays are assembled from NumPy buffers (``pa.Array.from_buffers``): ``pa.array`` and
# ``pa.scalar`` ask pandas whether their argument is one of its types, which imports it.

def _validity(valid: np.ndarray | None):
    """A validity bitmap from a boolean array (None when every value is valid)."""
    if valid is None or valid.all():
        return None, 0
    return pa.py_buffer(np.packbits(valid, bitorder="little")), int(len(valid) - np.count_nonzero(valid))


def _indices(values: np.ndarray) -> pa.Array:
    values = np.ascontiguousarray(values, dtype=np.int64)
    return pa.Array.from_buffers(pa.int64(), len(values), [None, pa.py_buffer(values)])


def _strings(values) -> pa.Array:
    """A large_string array from a sequence of str (None: null)."""
    encoded = [b"" if v is None else (v if isinstance(v, str) else str(v)).encode("utf-8") for v in values]
    offsets = np.zeros(len(encoded) + 1, dtype=np.int64)
    np.cumsum([len(b) for b in encoded], out=offsets[1:])
    valid = np.fromiter((v is not None for v in values), dtype=bool, count=len(encoded))
    bitmap, nulls = _validity(valid)
    return pa.LargeStringArray.from_buffers(len(encoded), pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded)),
                                            bitmap, nulls)


def _array(kind: str, values, mask=None) -> pa.Array:
    """An Arrow column of ``kind`` from a NumPy array or a list (NaN is null, as in
    ``from_pandas``; ``mask`` marks nulls)."""
    if kind == STR:
        return _strings(values)
    if kind == BOOL:
        data = np.asarray(values, dtype=bool)
        return pa.Array.from_buffers(pa.bool_(), len(data), [None, pa.py_buffer(np.packbits(data, bitorder="little"))])
    if kind == FLOAT:
        data = np.ascontiguousarray(values, dtype=np.float64)
        valid = ~np.isnan(data)
    else:
        data = np.ascontiguousarray(values, dtype=np.int64)
        valid = None if mask is None else ~np.asarray(mask, dtype=bool)
    bitmap, nulls = _validity(valid)
    return pa.Array.from_buffers(_ARROW[kind], len(data), [bitmap, pa.py_buffer(data)], nulls)


_CONSTANTS: dict = {}


def _constant(value, kind: str, n: int) -> pa.Array:
    """``value`` repeated ``n`` times. Arrow arrays are immutable, so one is shared by
    every table that needs it: the parameters a design does not vary are the same
    columns task after task (keyed by ``repr``, so 0.0 and -0.0 stay apart)."""
    key = (kind, n, type(value), repr(value))
    arr = _CONSTANTS.get(key)
    if arr is None:
        if len(_CONSTANTS) >= 4096:
            _CONSTANTS.clear()
        arr = _CONSTANTS[key] = _make_constant(value, kind, n)
    return arr


def _make_constant(value, kind: str, n: int) -> pa.Array:
    if kind == STR:
        if value is None:
            return pa.nulls(n, pa.large_string())
        data = (value if isinstance(value, str) else str(value)).encode("utf-8")
        offsets = np.arange(n + 1, dtype=np.int64) * len(data)
        return pa.LargeStringArray.from_buffers(n, pa.py_buffer(offsets), pa.py_buffer(data * n))
    if kind == FLOAT:
        return _array(FLOAT, np.full(n, value, dtype=np.float64))
    if kind == BOOL:
        return _array(BOOL, np.full(n, bool(value)))
    return _array(INT, np.full(n, value, dtype=np.int64))


def _ids(point: int, first_rep: int, lengths: np.ndarray) -> pa.Array:
    """The run_id column: each repetition's id repeated over its rows."""
    ids = _strings([run_id(point, first_rep + i) for i in range(len(lengths))])
    return ids.take(_indices(np.repeat(np.arange(len(lengths), dtype=np.int64), lengths)))


def _nullable_ints(values: list) -> pa.Array:
    mask = [v is None for v in values]
    return _array(NULLABLE, [0 if v is None else v for v in values], mask)


@lru_cache(maxsize=None)
def _pandas_version() -> str:
    from importlib.metadata import version

    return version("pandas")


#: whether pyarrow's pandas metadata has the key "attributes" (DataFrame.attrs): from 22.0
_WRITES_ATTRIBUTES = int(pa.__version__.split(".")[0]) >= 22


def _logical(arrow_type) -> str:
    from pyarrow.pandas_compat import get_logical_type  # pure pyarrow: loads no pandas

    return get_logical_type(arrow_type)


def _schema(names: list[str], kinds: list[str]) -> pa.Schema:
    """The schema ``pa.Table.from_pandas(df, preserve_index=False)`` gives a DataFrame of
    these columns and dtypes, its ``pandas`` metadata included."""
    columns = [{"name": name, "field_name": name, "pandas_type": _logical(_ARROW[kind]),
                "numpy_type": kind, "metadata": None} for name, kind in zip(names, kinds)]
    meta = {"index_columns": [], "column_indexes": [], "columns": columns}
    if _WRITES_ATTRIBUTES:  # DataFrame.attrs in the metadata: pyarrow 22 on (apache/arrow#47147)
        meta["attributes"] = {}
    meta.update({"creator": {"library": "pyarrow", "version": pa.__version__},
                 "pandas_version": _pandas_version()})
    return pa.schema([pa.field(name, _ARROW[kind]) for name, kind in zip(names, kinds)],
                     metadata={b"pandas": json.dumps(meta).encode("utf8")})


_PLANS: dict = {}


def _plan(columns: list, max_areas: int, extra: dict) -> tuple:
    """What ``_conform`` does to columns of these names and kinds: per output column
    ("col", input index, arrow type to cast to or None), ("pad", arrow type), ("false",)
    or ("extra", key, kind); and the output schema. The same for every task of a design
    point (and mostly of a sweep), so made once."""
    present = {name: (i, kind) for i, (name, kind, _) in enumerate(columns)}
    families = {m.group(1) for name in present
                if (m := _FAMILY.match(name)) and f"{m.group(1)}_0" in present}
    names: list[str] = []
    kinds: list[str] = []
    ops: list[tuple] = []
    for i, (name, kind, arr) in enumerate(columns):
        m = _FAMILY.match(name)
        if m and m.group(1) in families:
            if m.group(2) != "0":
                continue
            kind = NULLABLE if kind in (INT, NULLABLE) else kind
            for k in range(max_areas):
                member = f"{m.group(1)}_{k}"
                names.append(member)
                kinds.append(kind)
                if member in present:
                    j = present[member][0]
                    same = columns[j][2].type == _ARROW[kind]
                    ops.append(("col", j, None if same else _ARROW[kind]))
                elif kind == BOOL:  # conform_table's astype(bool) of a missing value
                    ops.append(("false",))
                else:
                    ops.append(("pad", _ARROW[kind]))
        else:
            names.append(name)
            kinds.append(kind)
            ops.append(("col", i, None))
        if name == "rep" and extra:
            for key, value in extra.items():
                if key not in present:
                    names.append(key)
                    kinds.append(_kind_of(value))
                    ops.append(("extra", key, kinds[-1]))
    return tuple(ops), _schema(names, kinds)


def _conform(columns: list[tuple[str, str, pa.Array]], n: int, max_areas: int, extra: dict) -> pa.Table:
    """``dataset.conform_table`` then ``from_pandas``, on Arrow columns of known kinds:
    per-area families (``x_0``, ``x_1``, ...) padded to ``max_areas`` and nullable,
    ``extra`` constant columns after ``rep``."""
    key = (tuple((name, kind, arr.type) for name, kind, arr in columns), max_areas,
           tuple((k, _kind_of(v)) for k, v in extra.items()))
    plan = _PLANS.get(key)
    if plan is None:
        if len(_PLANS) >= 1024:
            _PLANS.clear()
        plan = _PLANS[key] = _plan(columns, max_areas, extra)
    ops, schema = plan
    arrays = []
    for op in ops:
        how = op[0]
        if how == "col":
            arr = columns[op[1]][2]
            arrays.append(arr if op[2] is None else arr.cast(op[2]))
        elif how == "pad":
            arrays.append(pa.nulls(n, op[1]))
        elif how == "false":
            arrays.append(_array(BOOL, np.zeros(n, dtype=bool)))
        else:
            arrays.append(_constant(extra[op[1]], op[2], n))
    return pa.Table.from_arrays(arrays, schema=schema)


def _runs(params, point: int, seed: int, first_rep: int, recs: list) -> tuple[list, int]:
    """The columns of ``result._runs_table``, in its order, with their kinds."""
    n = len(recs)
    cols = [("run_id", STR, _strings([run_id(point, first_rep + i) for i in range(n)])),
            ("point", INT, _constant(point, INT, n)),
            ("rep", INT, _array(INT, np.arange(first_rep, first_rep + n, dtype=np.int64))),
            ("seed", INT, _constant(seed, INT, n))]
    for name, value in param_columns(params).items():
        kind = _kind_of(value)
        cols.append((name, kind, _constant(value, kind, n)))
    for name, dtype, values in run_column_values(params, recs):
        kind = {"int64": INT, "Int64": NULLABLE, "float64": FLOAT, "str": STR}[dtype]
        cols.append((name, kind, _nullable_ints(values) if kind == NULLABLE else _array(kind, values)))
    return cols, n


def _stacked(point: int, first_rep: int, lengths, parts: list[tuple[str, str, list]]) -> tuple[list, int]:
    """``result._stack``: run_id, point, rep, then each column's per-repetition arrays
    concatenated."""
    lengths = np.asarray(lengths, dtype=np.int64)
    n = int(lengths.sum())
    reps = np.arange(first_rep, first_rep + len(lengths), dtype=np.int64)
    cols = [("run_id", STR, _ids(point, first_rep, lengths)), ("point", INT, _constant(point, INT, n)),
            ("rep", INT, _array(INT, np.repeat(reps, lengths)))]
    dtypes = {INT: np.int64, FLOAT: np.float64, BOOL: bool}
    for name, kind, arrays in parts:
        values = np.concatenate(arrays).astype(dtypes[kind], copy=False) if arrays else np.zeros(0, dtypes[kind])
        cols.append((name, kind, _array(kind, values)))
    return cols, n


def _record(params, name: str, point: int, seed: int, first_rep: int, recs: list):
    """The columns of the record table ``name``: ``result.record_parts`` stacked, then what
    the table has beyond them (events' seed, trace's phase names, robots' lost_tick), as
    ``result.py``'s pandas tables add them."""
    cols, n = _stacked(point, first_rep, *record_parts(params, name, recs))
    if name == "events":
        cols.insert(3, ("seed", INT, _constant(seed, INT, n)))
    elif name == "trace":
        i = [c[0] for c in cols].index("phase")
        cols[i] = ("phase", STR, _strings(TRACE_PHASES).take(cols[i][2]))
    elif name == "robots":
        lost = robots_lost_tick(params, recs)
        cols.append(("lost_tick", NULLABLE, _array(NULLABLE, lost, lost < 0)))  # null while the robot lives
    return cols, n


def task_tables(params, recs: list, *, point: int, seed: int, first_rep: int, record: tuple,
                max_areas: int, extra: dict) -> dict[str, pa.Table]:
    """``{"runs": ..., <each table of record>: ...}`` for the repetitions ``recs`` (from
    ``first_rep`` on) of design point ``point``, each an Arrow table in the sweep's schema:
    what ``conform_arrow`` makes of ``build_result``'s DataFrames."""
    cols, n = _runs(params, point, seed, first_rep, recs)
    out = {"runs": _conform(cols, n, max_areas, {})}
    for name in record:
        cols, n = _record(params, name, point, seed, first_rep, recs)
        out[name] = _conform(cols, n, max_areas, extra)
    return out
