"""diabench's Python side: write a predictor that runs inside the diabench loop.

diabench (the Rust harness) embeds this venv's Python. Given
``--predictors LABEL=py:PATH.py:CLASS`` it imports PATH.py, makes one ``CLASS()`` per
process, and on every simulation step calls ``predict(batch)`` once with all of that
step's frames as one ragged :class:`Batch`; ``predict`` returns an :class:`Output`.
Start from ``examples/python/template_predictor.py``. The numpy baselines in
:mod:`diabench.baselines` reproduce the harness's own ``cv`` and ``nearest`` exactly.

:func:`generate`, :func:`run`, :func:`bench`, :func:`check` and :func:`compare`
(:mod:`diabench.api`) drive
the harness from Python: predictors given as classes, instances or the built-in names,
results as a :class:`Report`, the gate's regressions as data.

:func:`load_report` (:mod:`diabench.report`) reads a ``bench`` output's report.json as
typed rows and flat tables (``Report.table()``, ``to_pandas()``, ``to_polars()``).

For training elsewhere, ``diabench export`` writes labelled samples as one ``.npz``;
:func:`load_npz` (:mod:`diabench.data`) reads it, and ``diabench.TorchDataset`` with
:func:`collate` / :func:`collate_padded` serves it to PyTorch (torch is imported only
when ``TorchDataset`` is first asked for, so it is not in ``__all__``).
"""

from typing import Any

from diabench import api as _api
from diabench.api import *  # noqa: F403 (its __all__: generate, run, bench, check, …)
from diabench.data import Graph, Samples, collate, collate_padded, load_npz
from diabench.protocol import (
    FEATURE_NAMES,
    FEATURE_UNITS,
    PROB_TOLERANCE,
    Batch,
    Output,
    Predictor,
    segment_sum,
    softmax_per_graph,
)
from diabench.report import Report, ReportError, Row, Value, load_report

__all__ = [
    *_api.__all__,
    "FEATURE_NAMES",
    "FEATURE_UNITS",
    "PROB_TOLERANCE",
    "Batch",
    "Graph",
    "Output",
    "Predictor",
    "Report",
    "ReportError",
    "Row",
    "Samples",
    "Value",
    "collate",
    "collate_padded",
    "load_npz",
    "load_report",
    "segment_sum",
    "softmax_per_graph",
]


def __getattr__(name: str) -> Any:
    # `diabench.TorchDataset` imports torch on first use (see diabench.data).
    if name == "TorchDataset":
        from diabench import data

        return data.TorchDataset
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
