"""The contract between diabench and a Python predictor: what it gets, what it returns.

Every simulation step (0.1 s) the harness calls ``predictor.predict(batch)`` ONCE with
all of that step's frames — one frame per vehicle that has an active point — packed as
one ragged :class:`Batch`. A frame is a semantic graph: its nodes are the candidate
DIAs (dynamic insertion areas) the vehicle (the *ego*) may end up in; node 0 of each
graph is the ego's own front gap (the reference DIA). The predictor returns, per node,
the probability that the ego inserts into it (each graph's probabilities sum to 1), and
optionally a 3-D Gaussian mixture over where and when: ``(y_s1, y_s2, y_t)`` = the ego's
distance to travel to the point (m), the DIA rear's distance behind the ego then (m),
and the time until the insertion (s). The harness stores the answer before the outcome
exists and scores it when the label arrives.

The harness checks every answer and fails the scene with a message naming what was
expected and what came back: wrong shapes, a dtype other than float32/float64, NaN or
infinite values, negative probabilities, a graph whose probabilities do not sum to 1
within :data:`PROB_TOLERANCE`, mixture weights that do not, a Cholesky factor that is
not lower-triangular with a positive diagonal. Without a mixture (``weights``,
``means`` and ``chol`` all ``None``) the mixture metrics are reported as n/a for the
predictor.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Protocol

import numpy as np
import numpy.typing as npt

#: The node features, in the order of the last axis of :attr:`Batch.features`
#: (the paper's Table I). Must match the harness's ``predict_api::FEATURES``; the batch
#: carries the harness's own list too (:attr:`Batch.feature_names`), so a model trained
#: on another layout can refuse to run.
FEATURE_NAMES: tuple[str, ...] = (
    "l",
    "theta",
    "v_f",
    "v_r",
    "a_f",
    "a_r",
    "d_lon_f",
    "d_lon_r",
    "d_lat_f",
    "d_lat_r",
)
#: Units of :data:`FEATURE_NAMES`, in order.
FEATURE_UNITS: tuple[str, ...] = (
    "m",
    "rad",
    "m/s",
    "m/s",
    "m/s^2",
    "m/s^2",
    "m",
    "m",
    "m",
    "m",
)
# Indices into the feature axis (l = DIA length; theta = path heading at its centre;
# v/a = the front (f) and rear (r) boundary's speed and acceleration; d_lon = their
# signed distance to the active point along the path, negative before it; d_lat = their
# lateral offset from the path).
L, THETA, V_F, V_R, A_F, A_R, D_LON_F, D_LON_R, D_LAT_F, D_LAT_R = range(10)

#: How far a graph's probabilities (and a node's mixture weights) may sum from 1.
PROB_TOLERANCE = 1e-4


@dataclass(frozen=True)
class Batch:
    """All frames of one simulation step, ragged: graph ``g`` owns the node rows
    ``offsets[g]:offsets[g + 1]`` of every per-node array.

    Attributes:
        features: float32 ``[nodes, history, features]`` — each node's last
            ``history`` steps of the Table I features (raw units, oldest first; the
            last step is now). A node that did not exist at an older step repeats its
            nearest newer value.
        offsets: int64 ``[graphs + 1]``, ``offsets[0] == 0``, ``offsets[-1] == nodes``;
            every graph has at least one node.
        ego_ids: per graph, the SUMO id of the vehicle the frame is about; ``None``
            when the caller has no frame identity (``diabench score`` on sample files).
        times: float64 ``[graphs]``, the simulation time of the frame (s); ``None``
            like ``ego_ids``.
        dia_ids: per node, the DIA's stable id ``p<path>|<front>|<rear>`` (as in
            events.jsonl); ``None`` like ``ego_ids``.
        feature_names: the harness's names of the feature axis (:data:`FEATURE_NAMES`).
        feature_units: their units (:data:`FEATURE_UNITS`).
    """

    features: npt.NDArray[np.float32]
    offsets: npt.NDArray[np.int64]
    ego_ids: Optional[list[str]]
    times: Optional[npt.NDArray[np.float64]]
    dia_ids: Optional[list[str]]
    feature_names: tuple[str, ...]
    feature_units: tuple[str, ...]

    @property
    def graphs(self) -> int:
        """Number of graphs (frames) in the batch."""
        return len(self.offsets) - 1

    @property
    def nodes(self) -> int:
        """Number of node rows, over all graphs."""
        return int(self.offsets[-1])

    def sizes(self) -> npt.NDArray[np.int64]:
        """Nodes per graph, ``[graphs]``."""
        return np.diff(self.offsets)

    def graph_of_node(self) -> npt.NDArray[np.int64]:
        """For each node row, the index of its graph, ``[nodes]``."""
        return np.repeat(np.arange(self.graphs, dtype=np.int64), self.sizes())

    def first_nodes(self) -> npt.NDArray[np.int64]:
        """The row of each graph's node 0 (its reference DIA), ``[graphs]``."""
        return self.offsets[:-1]

    def current(self) -> npt.NDArray[np.float32]:
        """The current step's features, ``[nodes, features]``."""
        return self.features[:, -1, :]

    def graph(self, g: int) -> npt.NDArray[np.float32]:
        """Graph ``g``'s features, ``[its nodes, history, features]`` (a view)."""
        return self.features[self.offsets[g] : self.offsets[g + 1]]


@dataclass
class Output:
    """A predictor's answer for one :class:`Batch`.

    Attributes:
        probs: float64 or float32 ``[nodes]`` — per node, the probability that the ego
            inserts into that DIA; each graph's slice sums to 1 (within
            :data:`PROB_TOLERANCE`), none negative.
        weights: optional ``[nodes, K]`` mixture weights per node (each row sums to 1).
        means: optional ``[nodes, K, 3]`` component means over
            ``(y_s1 m, y_s2 m, y_t s)``.
        chol: optional ``[nodes, K, 3, 3]`` lower-triangular Cholesky factors ``L`` of
            the component covariances (``cov = L @ L.T``; positive diagonal, zeros
            above it).

    Give all three of ``weights``, ``means`` and ``chol``, or none (the mixture metrics
    are then n/a for this predictor). The harness also accepts a ``dict`` with these
    keys, or a bare ``probs`` array.
    """

    probs: npt.NDArray[np.floating]
    weights: Optional[npt.NDArray[np.floating]] = None
    means: Optional[npt.NDArray[np.floating]] = None
    chol: Optional[npt.NDArray[np.floating]] = None


class Predictor(Protocol):
    """What ``py:PATH.py:CLASS`` must name: a class made with no arguments, once per
    process, whose ``predict`` takes one step's :class:`Batch`."""

    def predict(self, batch: Batch) -> Output: ...


def segment_sum(values: npt.ArrayLike, offsets: npt.NDArray[np.int64]) -> np.ndarray:
    """Per graph, the sum of its nodes' ``values`` (along the first axis), ``[graphs, …]``.

    Every graph has at least one node, so ``np.add.reduceat`` is exact here.
    """
    return np.add.reduceat(np.asarray(values), offsets[:-1], axis=0)


def softmax_per_graph(
    logits: npt.ArrayLike, offsets: npt.NDArray[np.int64]
) -> npt.NDArray[np.float64]:
    """Per-graph softmax of per-node scores ``[nodes]``, in float64 (max-shifted, so
    large logits do not overflow): the usual way to turn a model's node scores into
    :attr:`Output.probs`."""
    x = np.asarray(logits, dtype=np.float64)
    sizes = np.diff(offsets)
    shifted = x - np.repeat(np.maximum.reduceat(x, offsets[:-1]), sizes)
    e = np.exp(shifted)
    return e / np.repeat(np.add.reduceat(e, offsets[:-1]), sizes)
