"""Merging OMPL benchmark logs: the tasks of one problem (each a planner and a chunk of runs)
into the one log a single ``benchmark`` call would have written.

OMPL's log format (``doc/markdown/benchmark.md``): a header (version, experiment, its
properties, host, date, set-up text, ``<seed> is the random seed``, ``<t> seconds per run``,
``<m> MB per run``, ``<n> runs per planner``, ``<s> seconds spent to collect the data``, enum
types), then ``<P> planners`` and one block per planner: its name, ``<C> common properties``
and their lines, ``<R> properties for each run`` and their names, ``<K> runs`` and K rows,
optionally ``<Q> progress properties for each run``, their names, ``<K> runs`` and K rows, and
a line ``.``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from ..errors import TacticalError

__all__ = ["PlannerBlock", "BenchmarkLog", "parse_log", "merge_logs"]


class LogFormatError(TacticalError, ValueError):
    """An OMPL benchmark log does not follow the format."""


@dataclass
class PlannerBlock:
    """One planner's block of a log: its name, common properties, run columns and rows, and the
    progress columns and rows when there are any."""

    name: str
    common: list[str]
    columns: list[str]
    rows: list[str]
    progress_columns: list[str] | None = None
    progress_rows: list[str] = field(default_factory=list)


@dataclass
class BenchmarkLog:
    """A parsed log: the lines before ``<P> planners`` and the planner blocks; :meth:`text` writes it."""

    header: list[str]  # everything before "<P> planners"
    planners: list[PlannerBlock]

    def text(self) -> str:
        out = list(self.header) + [f"{len(self.planners)} planners"]
        for b in self.planners:
            out += [b.name, f"{len(b.common)} common properties", *b.common,
                    f"{len(b.columns)} properties for each run", *b.columns, f"{len(b.rows)} runs", *b.rows]
            if b.progress_columns is not None:
                out += [f"{len(b.progress_columns)} progress properties for each run", *b.progress_columns,
                        f"{len(b.progress_rows)} runs", *b.progress_rows]
            out.append(".")
        return "\n".join(out) + "\n"


def _count(line: str, what: str, where: str) -> int:
    m = re.fullmatch(rf"(\d+) {what}", line.strip())
    if not m:
        raise LogFormatError(f"{where}: expected '<n> {what}', got {line[:60]!r}")
    return int(m.group(1))


def parse_log(text: str, where: str = "<log>") -> BenchmarkLog:
    """Split a log into its header and planner blocks (:class:`LogFormatError` when it is not one)."""
    lines = text.rstrip("\n").split("\n")
    try:
        start = next(i for i, ln in enumerate(lines) if re.fullmatch(r"\d+ planners", ln.strip()))
    except StopIteration:
        raise LogFormatError(f"{where}: no '<n> planners' line: not an OMPL benchmark log") from None
    n = int(lines[start].split()[0])
    i = start + 1
    blocks = []
    try:
        for _ in range(n):
            name = lines[i]
            c = _count(lines[i + 1], "common properties", where)
            common = lines[i + 2:i + 2 + c]
            i += 2 + c
            r = _count(lines[i], "properties for each run", where)
            columns = lines[i + 1:i + 1 + r]
            i += 1 + r
            k = _count(lines[i], "runs", where)
            rows = lines[i + 1:i + 1 + k]
            i += 1 + k
            block = PlannerBlock(name, common, columns, rows)
            if lines[i].strip().endswith("progress properties for each run"):
                q = _count(lines[i], "progress properties for each run", where)
                block.progress_columns = lines[i + 1:i + 1 + q]
                i += 1 + q
                k2 = _count(lines[i], "runs", where)
                block.progress_rows = lines[i + 1:i + 1 + k2]
                i += 1 + k2
            if lines[i].strip() != ".":
                raise LogFormatError(f"{where}: planner {name!r} does not end with '.'")
            i += 1
            blocks.append(block)
    except IndexError:
        raise LogFormatError(f"{where}: ends inside a planner block (truncated)") from None
    return BenchmarkLog(lines[:start], blocks)


def _set_header(header: list[str], pattern: str, value: str) -> list[str]:
    return [re.sub(pattern, value, ln) if re.fullmatch(pattern + r".*", ln) else ln for ln in header]


def merge_logs(texts: list[str], planners_order: list[str] | None = None, where: str = "<logs>") -> str:
    """One log from the logs of one problem's tasks: the first log's header (runs per planner and
    seconds collecting set to the totals), one block per planner with every task's runs in the
    order given (a planner's chunks concatenated: rows and progress rows). Every log must be of
    the same experiment; a planner's chunks must have the same run columns."""
    logs = [parse_log(t, f"{where}[{i}]") for i, t in enumerate(texts)]
    if not logs:
        raise LogFormatError(f"{where}: nothing to merge")
    exp = {next((ln for ln in lg.header if ln.startswith("Experiment ")), None) for lg in logs}
    if len(exp) != 1:
        raise LogFormatError(f"{where}: logs of different experiments: {sorted(map(str, exp))}")
    merged: dict[str, PlannerBlock] = {}
    for lg in logs:
        for b in lg.planners:
            if b.name not in merged:
                merged[b.name] = PlannerBlock(b.name, list(b.common), list(b.columns), list(b.rows),
                                              None if b.progress_columns is None else list(b.progress_columns),
                                              list(b.progress_rows))
                continue
            m = merged[b.name]
            if m.columns != b.columns or m.progress_columns != b.progress_columns:
                raise LogFormatError(f"{where}: planner {b.name!r} has other run columns in another task")
            m.rows += b.rows
            m.progress_rows += b.progress_rows
    names = list(merged)
    if planners_order:
        rank = {p: i for i, p in enumerate(planners_order)}
        names.sort(key=lambda n: rank.get(n.split("_", 1)[-1], len(rank)))
    blocks = [merged[n] for n in names]
    runs = {len(b.rows) for b in blocks}
    seconds = 0.0
    for lg in logs:
        for ln in lg.header:
            m = re.fullmatch(r"([0-9.eE+-]+) seconds spent to collect the data", ln.strip())
            if m:
                seconds += float(m.group(1))
    header = _set_header(logs[0].header, r"\d+ runs per planner", f"{max(runs)} runs per planner")
    header = _set_header(header, r"[0-9.eE+-]+ seconds spent to collect the data",
                         f"{seconds:g} seconds spent to collect the data")
    return BenchmarkLog(header, blocks).text()
