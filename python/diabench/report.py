"""A report as data: :func:`load_report` reads what ``diabench bench`` (or ``report``) wrote.

``report.json`` is the benchmark's one record of its scores: every results row (a
predictor on a family, regulation and horizon, with its counts and metrics, each metric a
value and its 95 % run-bootstrap interval), the paired comparisons, the transfer table,
the regulation effects, the failed and deadlocked runs, and the timing. :class:`Report`
gives it back as typed rows and as flat tables (a list of dicts, one key per column) that
go straight into a DataFrame::

    import diabench
    report = diabench.load_report("results/default")
    rows = report.table(horizon="all", regulation="all")
    df = report.to_pandas()            # needs pandas; to_polars() needs polars
    report.metric("sgn", "skill_accuracy")  # Value(value=0.17, ci=(0.10, 0.257))

Nothing here recomputes a score: every number is the harness's, read as written.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "Comparison",
    "Report",
    "ReportError",
    "Row",
    "TransferRow",
    "Value",
    "load_report",
]

#: The key every cell of a row names "over all of them" with (family, regulation, horizon).
ALL = "all"


class ReportError(ValueError):
    """A file that is not a readable report; the message names the file and what is wrong."""


@dataclass(frozen=True)
class Value:
    """A metric's value and its 95 % run-bootstrap interval.

    ``ci`` is ``None`` where the cell rests on fewer runs than the suite's ``min_runs``
    (a bootstrap over so few runs says nothing); ``value`` is NaN where the metric has no
    value (report.md's "n/a", JSON ``null``).
    """

    value: float
    ci: tuple[float, float] | None

    @property
    def low(self) -> float | None:
        return None if self.ci is None else self.ci[0]

    @property
    def high(self) -> float | None:
        return None if self.ci is None else self.ci[1]

    def excludes_zero(self) -> bool:
        """True when the interval lies wholly above or below 0 (a skill or a paired
        difference that is not noise); False without an interval."""
        return self.ci is not None and (self.ci[0] > 0.0 or self.ci[1] < 0.0)


@dataclass(frozen=True)
class Row:
    """One results row: a predictor on a (family, regulation, horizon) cell, ``"all"``
    where the row is over all of them."""

    predictor: str
    family: str
    regulation: str
    horizon: str
    counts: Mapping[str, int]
    metrics: Mapping[str, Value]

    def flat(self, intervals: bool = True) -> dict[str, Any]:
        """The row as one dict: its keys, counts, and per metric ``M`` (with
        ``intervals``) ``M_low`` and ``M_high`` beside it (``None`` without an interval)."""
        out: dict[str, Any] = {
            "predictor": self.predictor,
            "family": self.family,
            "regulation": self.regulation,
            "horizon": self.horizon,
        }
        out.update(self.counts)
        for name, v in self.metrics.items():
            out[name] = v.value
            if intervals:
                out[f"{name}_low"] = v.low
                out[f"{name}_high"] = v.high
        return out


@dataclass(frozen=True)
class Comparison:
    """A paired comparison on one family: ``a − b`` on the same resampled runs."""

    family: str
    metric: str
    a: str
    b: str
    difference: Value
    minimum_detectable: float | None


@dataclass(frozen=True)
class TransferRow:
    """The paper's transfer table: the zero-shot model against the family's in-domain
    model, on the same runs; ``gap`` = zero-shot − in-domain (paired)."""

    family: str
    metric: str
    zero_shot: Value
    in_domain: Value
    gap: Value


class Report:
    """A ``bench`` or ``report`` output, read from its report.json (see the module doc).

    Attributes mirror report.json: ``suite``, ``seed``, ``reference`` (the predictor the
    comparisons are measured against), ``stopped`` (a partial report: a signal stopped
    the run), ``rows``, ``comparisons``, ``transfer``, ``regulation_effects`` (dicts),
    ``failed_runs`` and ``deadlocked_runs`` (dicts), ``timing`` (seconds and rates by
    name), ``config``, ``versions`` and ``raw`` (the whole JSON).
    """

    def __init__(self, raw: Mapping[str, Any], path: Path | None = None) -> None:
        where = str(path) if path is not None else "report"
        self.path = path
        self.raw = raw
        self.suite: str = _field(raw, "suite", str, where)
        self.seed: int = _field(raw, "seed", int, where)
        self.reference: str | None = raw.get("reference")
        self.stopped: bool = bool(raw.get("stopped", False))
        self.min_runs: int | None = raw.get("min_runs")
        self.config: Mapping[str, Any] = raw.get("config") or {}
        self.versions: Mapping[str, str] = raw.get("versions") or {}
        self.timing: Mapping[str, float] = raw.get("timing") or {}
        results = _field(raw, "results", list, where)
        self.rows: list[Row] = [_row(r, f"{where}: results[{i}]") for i, r in enumerate(results)]
        self.comparisons: list[Comparison] = [
            _comparison(c, f"{where}: comparisons[{i}]")
            for i, c in enumerate(raw.get("comparisons") or [])
        ]
        self.transfer: list[TransferRow] = [
            _transfer(t, f"{where}: transfer[{i}]") for i, t in enumerate(raw.get("transfer") or [])
        ]
        self.regulation_effects: list[dict[str, Any]] = list(raw.get("regulation_effects") or [])
        self.failed_runs: list[dict[str, Any]] = list(raw.get("failed_runs") or [])
        self.deadlocked_runs: list[dict[str, Any]] = list(raw.get("deadlocked_runs") or [])

    def __repr__(self) -> str:
        partial = ", partial" if self.stopped else ""
        return (
            f"Report(suite={self.suite!r}, seed={self.seed}, {len(self.rows)} rows, "
            f"predictors={self.predictors()!r}{partial})"
        )

    def _repr_html_(self) -> str:
        """A notebook's view: the headline — each predictor's accuracy gain over the prior
        per family (over every regulation and horizon), with its 95 % interval; bold
        where the interval excludes 0."""
        families = list(dict.fromkeys(r.family for r in self.rows if r.family != ALL))
        head = "".join(f"<th>{html.escape(f)}</th>" for f in [*families, ALL])
        body = []
        for p in self.predictors():
            cells = []
            for f in [*families, ALL]:
                try:
                    v = self.metric(p, "skill_accuracy", family=f)
                except KeyError:
                    cells.append("<td></td>")
                    continue
                text = "n/a" if math.isnan(v.value) else f"{v.value:+.3f}"
                if v.ci is not None:
                    text += f" [{v.ci[0]:+.3f}, {v.ci[1]:+.3f}]"
                cells.append(f"<td><b>{text}</b></td>" if v.excludes_zero() else f"<td>{text}</td>")
            body.append(f"<tr><th>{html.escape(p)}</th>{''.join(cells)}</tr>")
        partial = " (partial: the run was stopped)" if self.stopped else ""
        return (
            f"<p>diabench report: suite <code>{html.escape(self.suite)}</code>, seed {self.seed}"
            f"{partial} — accuracy gain over the prior, 95 % intervals</p>"
            f"<table><tr><th>predictor</th>{head}</tr>{''.join(body)}</table>"
        )

    def predictors(self) -> list[str]:
        """The scored predictors, in the report's order."""
        return list(dict.fromkeys(r.predictor for r in self.rows))

    def select(
        self,
        predictor: str | Iterable[str] | None = None,
        family: str | Iterable[str] | None = None,
        regulation: str | Iterable[str] | None = None,
        horizon: str | Iterable[str] | None = None,
    ) -> list[Row]:
        """The rows whose keys match (a name, or any of several; ``None``: any)."""
        wanted = [
            (k, {v} if isinstance(v, str) else set(v))
            for k, v in (
                ("predictor", predictor),
                ("family", family),
                ("regulation", regulation),
                ("horizon", horizon),
            )
            if v is not None
        ]
        return [r for r in self.rows if all(getattr(r, k) in vs for k, vs in wanted)]

    def row(
        self, predictor: str, family: str = ALL, regulation: str = ALL, horizon: str = ALL
    ) -> Row:
        """The one row of a cell; ``KeyError`` naming the cell (and what the report has)
        when there is none."""
        for r in self.rows:
            if (r.predictor, r.family, r.regulation, r.horizon) == (
                predictor,
                family,
                regulation,
                horizon,
            ):
                return r
        raise KeyError(
            f"no row for predictor={predictor!r}, family={family!r}, regulation={regulation!r},"
            f" horizon={horizon!r} (predictors: {', '.join(self.predictors())}; families:"
            f" {', '.join(sorted({r.family for r in self.rows}))})"
        )

    def metric(
        self,
        predictor: str,
        metric: str,
        family: str = ALL,
        regulation: str = ALL,
        horizon: str = ALL,
    ) -> Value:
        """One metric of one cell (default: over everything)."""
        row = self.row(predictor, family, regulation, horizon)
        try:
            return row.metrics[metric]
        except KeyError:
            raise KeyError(
                f"row {predictor}/{family}/{regulation}/{horizon} has no metric {metric!r}"
                f" (it has: {', '.join(row.metrics)})"
            ) from None

    def table(
        self, *, intervals: bool = True, **keys: str | Iterable[str] | None
    ) -> list[dict[str, Any]]:
        """The results as a list of flat dicts (one per row, the columns of
        :meth:`Row.flat`), filtered like :meth:`select`: ``table(horizon="all")``."""
        return [r.flat(intervals) for r in self.select(**keys)]

    def transfer_table(self) -> list[dict[str, Any]]:
        """The transfer table as flat dicts: family, metric, zero_shot, in_domain, gap and
        the gap's interval."""
        return [
            {
                "family": t.family,
                "metric": t.metric,
                "zero_shot": t.zero_shot.value,
                "in_domain": t.in_domain.value,
                "gap": t.gap.value,
                "gap_low": t.gap.low,
                "gap_high": t.gap.high,
            }
            for t in self.transfer
        ]

    def comparison_table(self) -> list[dict[str, Any]]:
        """The paired comparisons as flat dicts: family, metric, a, b, difference (a − b),
        its interval and the minimum detectable difference."""
        return [
            {
                "family": c.family,
                "metric": c.metric,
                "a": c.a,
                "b": c.b,
                "difference": c.difference.value,
                "difference_low": c.difference.low,
                "difference_high": c.difference.high,
                "minimum_detectable": c.minimum_detectable,
            }
            for c in self.comparisons
        ]

    def to_pandas(self, *, intervals: bool = True, **keys: str | Iterable[str] | None) -> Any:
        """:meth:`table` as a ``pandas.DataFrame`` (pandas is not a dependency: install it
        to use this)."""
        try:
            import pandas
        except ImportError as e:
            raise ImportError("Report.to_pandas needs pandas (pip install pandas)") from e
        return pandas.DataFrame(self.table(intervals=intervals, **keys))

    def to_polars(self, *, intervals: bool = True, **keys: str | Iterable[str] | None) -> Any:
        """:meth:`table` as a ``polars.DataFrame`` (polars is not a dependency: install it
        to use this)."""
        try:
            import polars
        except ImportError as e:
            raise ImportError("Report.to_polars needs polars (pip install polars)") from e
        return polars.DataFrame(self.table(intervals=intervals, **keys))


def load_report(path: str | Path) -> Report:
    """Reads a report: a ``bench``/``report`` output folder (its report.json) or a
    report.json file itself (a baseline such as ``scenarios/suites/ci.baseline.json`` is one).

    Raises :class:`ReportError` naming the file when it is missing, not JSON, or not a
    report.
    """
    p = Path(path)
    file = p / "report.json" if p.is_dir() else p
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as e:
        hint = (
            ""
            if p.is_dir() or p.suffix == ".json"
            else " (give a bench output folder or its report.json)"
        )
        raise ReportError(f"{file}: cannot read: {e.strerror or e}{hint}") from None
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as e:
        raise ReportError(
            f"{file}: not a report (bad JSON at line {e.lineno}, column {e.colno}: {e.msg})"
        ) from None
    if not isinstance(raw, dict):
        raise ReportError(f"{file}: not a report (the JSON is not an object)")
    return Report(raw, file)


def _field(raw: Mapping[str, Any], key: str, kind: type, where: str) -> Any:
    if key not in raw:
        raise ReportError(f"{where}: not a report (no `{key}`)")
    value = raw[key]
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise ReportError(f"{where}: `{key}` should be {kind.__name__}, got {type(value).__name__}")
    return value


def _value(raw: Any, where: str) -> Value:
    if not isinstance(raw, Mapping) or "value" not in raw:
        raise ReportError(f'{where}: a metric should be {{"value": …, "ci": …}}, got {raw!r}')
    v = raw["value"]
    value = math.nan if v is None else float(v)
    ci = raw.get("ci")
    if ci is not None:
        if not (isinstance(ci, Sequence) and len(ci) == 2):
            raise ReportError(f"{where}: `ci` should be [low, high] or null, got {ci!r}")
        ci = (float(ci[0]), float(ci[1]))
    return Value(value, ci)


def _row(raw: Any, where: str) -> Row:
    if not isinstance(raw, Mapping):
        raise ReportError(f"{where}: a results row should be an object")
    predictor, family, regulation, horizon = (
        _field(raw, k, str, where) for k in ("predictor", "family", "regulation", "horizon")
    )
    counts = raw.get("counts") or {}
    metrics = _field(raw, "metrics", dict, where)
    return Row(
        predictor,
        family,
        regulation,
        horizon,
        counts={k: int(v) for k, v in counts.items()},
        metrics={name: _value(m, f"{where}: metrics.{name}") for name, m in metrics.items()},
    )


def _comparison(raw: Any, where: str) -> Comparison:
    return Comparison(
        family=_field(raw, "family", str, where),
        metric=_field(raw, "metric", str, where),
        a=_field(raw, "a", str, where),
        b=_field(raw, "b", str, where),
        difference=_value(raw.get("difference"), f"{where}: difference"),
        minimum_detectable=raw.get("minimum_detectable"),
    )


def _transfer(raw: Any, where: str) -> TransferRow:
    return TransferRow(
        family=_field(raw, "family", str, where),
        metric=_field(raw, "metric", str, where),
        zero_shot=_value(raw.get("zero_shot"), f"{where}: zero_shot"),
        in_domain=_value(raw.get("in_domain"), f"{where}: in_domain"),
        gap=_value(raw.get("gap"), f"{where}: gap"),
    )
