"""The harness's two non-learned baselines, ``cv`` and ``nearest``, in numpy.

They reproduce ``harness/sgn/src/baselines.rs`` operation for operation in float64 (the
float32 features widened first, the same additions in the same order, the same tie
rule), so run through the plug-in they score exactly like the Rust ones — the test that
the plug-in path loses nothing (``tests/py_predictor.rs``). Both read only the current
step of the features; both put 0.8 on the node they pick and spread the rest evenly.

Use them as ``py:examples/python/baselines.py:ConstantVelocity`` (or ``:NearestGap``),
or import them: ``from diabench.baselines import ConstantVelocity``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from diabench.protocol import D_LON_F, D_LON_R, V_F, V_R, Batch, Output

#: The assumed ego length for y_s2, m.
EGO_LENGTH = 5.0
#: The probability put on the chosen node.
CHOSEN_P = 0.8


def ego(batch: Batch) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Per graph, the ego's distance to the active point and its speed, read from the
    reference DIA (node 0), whose rear boundary is the ego's front bumper."""
    reference = batch.current()[batch.first_nodes()].astype(np.float64)
    return -reference[:, D_LON_R], reference[:, V_R]


def arrival_time(
    distance: npt.NDArray[np.float64], speed: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """When the ego reaches the point at constant speed (at least 0.5 m/s); 0 once
    past it. ``np.fmax`` is Rust's ``f64::max``."""
    return np.where(distance <= 0.0, 0.0, distance / np.fmax(speed, 0.5))


def mixtures(batch: Batch) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One wide Gaussian per node around the constant-velocity guess: (weights
    ``[N,1]``, means ``[N,1,3]``, lower-Cholesky factors ``[N,1,3,3]``)."""
    d_e, v_e = ego(batch)
    t = arrival_time(d_e, v_e)
    per_node = batch.graph_of_node()
    d_node, t_node = d_e[per_node], t[per_node]
    now = batch.current().astype(np.float64)
    rear_at_t = now[:, D_LON_R] + now[:, V_R] * t_node
    s2 = -EGO_LENGTH - rear_at_t
    s2[batch.first_nodes()] = 0.0
    n = batch.nodes
    means = np.stack([np.fmax(d_node, 0.0), s2, t_node], axis=-1).reshape(n, 1, 3)
    chol = np.zeros((n, 1, 3, 3))
    # Standard deviations: the Rust baseline squares these into its variances, and the
    # harness's L·Lᵀ gives the very same squares.
    chol[:, 0, 0, 0] = np.fmax(2.0, 0.2 * np.abs(d_node))
    chol[:, 0, 1, 1] = 10.0
    chol[:, 0, 2, 2] = np.fmax(0.5, 0.3 * t_node)
    return np.ones((n, 1)), means, chol


def soft_choice(batch: Batch, chosen: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
    """Per node: :data:`CHOSEN_P` on each graph's chosen node (an index within the
    graph), the rest spread evenly over its other nodes; 1 for a one-node graph."""
    sizes = batch.sizes()
    per_node = batch.graph_of_node()
    within = np.arange(batch.nodes) - batch.offsets[per_node]
    rest = (1.0 - CHOSEN_P) / np.maximum(sizes - 1, 1).astype(np.float64)
    probs = np.where(within == chosen[per_node], CHOSEN_P, rest[per_node])
    probs[sizes[per_node] == 1] = 1.0
    return probs


def first_argmin(batch: Batch, score: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
    """Per graph, the node with the smallest finite score (ties: the lower index);
    node 0 when none is finite. Non-candidates carry +inf."""
    chosen = np.zeros(batch.graphs, dtype=np.int64)
    for g in range(batch.graphs):
        own = score[batch.offsets[g] : batch.offsets[g + 1]]
        j = int(np.argmin(own))
        if np.isfinite(own[j]):
            chosen[g] = j
    return chosen


def _answer(batch: Batch, score: npt.NDArray[np.float64]) -> Output:
    score[batch.first_nodes()] = np.inf  # node 0 is never a candidate
    weights, means, chol = mixtures(batch)
    return Output(
        probs=soft_choice(batch, first_argmin(batch, score)),
        weights=weights,
        means=means,
        chol=chol,
    )


class ConstantVelocity:
    """``cv``: the gap the ego reaches first if everyone keeps their speed — the one
    that holds the active point when the ego arrives there (the one whose centre is
    nearest the point then, if several); else the ego's own front gap."""

    def predict(self, batch: Batch) -> Output:
        d_e, v_e = ego(batch)
        t = arrival_time(d_e, v_e)[batch.graph_of_node()]
        now = batch.current().astype(np.float64)
        rear = now[:, D_LON_R] + now[:, V_R] * t
        front = now[:, D_LON_F] + now[:, V_F] * t
        holds = (rear <= 0.0) & (front >= 0.0)
        score = np.where(holds, np.abs(rear + front), np.inf)
        return _answer(batch, score)


class NearestGap:
    """``nearest``: the gap whose centre is nearest the active point now."""

    def predict(self, batch: Batch) -> Output:
        now = batch.current().astype(np.float64)
        score = np.abs(0.5 * (now[:, D_LON_F] + now[:, D_LON_R]))
        return _answer(batch, score)
