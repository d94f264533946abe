"""A template Python predictor for diabench: copy this file and fill in ``predict``.

Run it in the loop on one scene::

    diabench run --scenario SCENE_DIR --out OUT \
        --predictors mine=py:path/to/my_predictor.py:MyPredictor,cv

or in a whole benchmark (the workers load it too)::

    diabench bench --suite scenarios/suites/ci.toml --out OUT \
        --predictors mine=py:path/to/my_predictor.py:MyPredictor,cv,nearest

The file is imported into diabench's embedded Python (the project venv: install your
own packages there with ``.venv/bin/pip install ...``); its folder is put first on
``sys.path``, so modules beside it import. ``MyPredictor()`` is made once per process,
with no arguments. An exception here fails the scene with your traceback's last lines;
a wrong answer fails it with what was expected and what came back.
"""

from __future__ import annotations

import numpy as np

from diabench import FEATURE_NAMES, Batch, Output, softmax_per_graph
from diabench.protocol import D_LON_F, D_LON_R


class MyPredictor:
    def __init__(self) -> None:
        # Load weights here (once per process), e.g. a torch model in eval mode.
        self.scale = 10.0

    def predict(self, batch: Batch) -> Output:
        # The layout you were trained on must be the harness's.
        if batch.feature_names != FEATURE_NAMES:
            raise ValueError(f"trained on {FEATURE_NAMES}, got {batch.feature_names}")
        # batch.features: float32 [nodes, history, 10]; graph g owns the rows
        # batch.offsets[g]:batch.offsets[g+1]; node 0 of each graph is the ego's own gap.
        now = batch.current().astype(np.float64)  # [nodes, 10], the current step
        centre = 0.5 * (now[:, D_LON_F] + now[:, D_LON_R])
        logits = -np.abs(centre) / self.scale  # nearer gaps score higher
        probs = softmax_per_graph(logits, batch.offsets)  # each graph sums to 1

        # Optional: a 3-D Gaussian mixture per node over (y_s1 m, y_s2 m, y_t s).
        # Leave weights/means/chol as None to have the mixture metrics reported n/a.
        n, k = batch.nodes, 1
        weights = np.ones((n, k))
        means = np.zeros((n, k, 3))
        ego_distance = -now[batch.first_nodes(), D_LON_R]  # per graph, from node 0
        means[:, 0, 0] = np.maximum(ego_distance, 0.0)[batch.graph_of_node()]
        chol = np.zeros((n, k, 3, 3))  # lower-triangular, positive diagonal
        chol[:, :, 0, 0], chol[:, :, 1, 1], chol[:, :, 2, 2] = 5.0, 10.0, 2.0
        return Output(probs=probs, weights=weights, means=means, chol=chol)
