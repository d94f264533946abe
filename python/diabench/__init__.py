"""diabench's Python side: write a predictor that runs inside the diabench loop.

diabench (the Rust harness) embeds this venv's Python. Given
``--predictors LABEL=py:PATH.py:CLASS`` it imports PATH.py, makes one ``CLASS()`` per
process, and on every simulation step calls ``predict(batch)`` once with all of that
step's frames as one ragged :class:`Batch`; ``predict`` returns an :class:`Output`.
Start from ``examples/python/template_predictor.py``. The numpy baselines in
:mod:`diabench.baselines` reproduce the harness's own ``cv`` and ``nearest`` exactly.
"""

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

__all__ = [
    "FEATURE_NAMES",
    "FEATURE_UNITS",
    "PROB_TOLERANCE",
    "Batch",
    "Output",
    "Predictor",
    "segment_sum",
    "softmax_per_graph",
]
