"""What a report is made of: its settings, figures and tables (:class:`Report`), and the
writer that puts files in its folder. Every section module (``paired``, ``scorecard``,
``markdown``) reads a :class:`Report`; ``build`` fills it."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from ..errors import OutputError

if TYPE_CHECKING:
    from ..analysis import Dataset

__all__ = ["Setting", "Figure", "Report", "Writer"]


@dataclass(frozen=True)
class Setting:
    """An environment setting: the ``env`` name and ``rates`` (JSON text) of some runs."""

    env: str
    rates: str
    label: str
    slug: str

    @property
    def key(self) -> tuple[str, str]:
        return (self.env, self.rates)

    def select(self, runs: pd.DataFrame) -> pd.DataFrame:
        return runs[(runs["env"] == self.env) & (runs["rates"] == self.rates)]


@dataclass
class Figure:
    file: str
    kind: str      # "interarrival", "events", "accuracy_time", "accuracy_over_time", "scorecard"
    title: str
    caption: str
    setting: Setting | None = None


@dataclass
class Report:
    """What :func:`make_report` wrote (all paths relative to ``out``)."""

    dataset: Dataset
    out: Path
    keys: list[str]
    settings: list[Setting]
    summary: pd.DataFrame
    interarrival: pd.DataFrame | None = None
    paired: pd.DataFrame | None = None   # report/paired.py
    figures: list[Figure] = field(default_factory=list)
    tables: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    sections_skipped: dict[str, str] = field(default_factory=dict)
    scorecard: pd.DataFrame | None = None

    @property
    def files(self) -> list[str]:
        return [f.file for f in self.figures] + self.tables + ["report.md", "report.json"]



class Writer:
    """Writes a report's files into its (staging) folder; a failure is an OutputError."""


    def __init__(self, out: Path, dpi: int):
        self.out, self.dpi = out, dpi

    def figure(self, fig, name: str) -> str:
        try:
            fig.savefig(self.out / name, dpi=self.dpi)
        except OSError as e:
            raise OutputError(f"cannot write {self.out / name}: {e.strerror or e}") from None
        return name

    def csv(self, df: pd.DataFrame, name: str) -> str:
        try:
            df.to_csv(self.out / name, index=False)
        except OSError as e:
            raise OutputError(f"cannot write {self.out / name}: {e.strerror or e}") from None
        return name

    def text(self, text: str, name: str) -> str:
        try:
            (self.out / name).write_text(text, encoding="utf-8")
        except OSError as e:
            raise OutputError(f"cannot write {self.out / name}: {e.strerror or e}") from None
        return name
