"""A predictor that needs a keyword argument (tests/py_predictor.rs, the suite's
[[predictor]] table)."""

import numpy as np

from diabench import Batch, Output


class OwnGap:
    """Puts `p` on each graph's node 0 (the ego's own gap), the rest evenly."""

    def __init__(self, p: float) -> None:
        self.p = p

    def predict(self, batch: Batch) -> Output:
        sizes = batch.sizes()
        rest = (1.0 - self.p) / np.maximum(sizes - 1, 1)
        probs = np.repeat(rest, sizes)
        probs[batch.first_nodes()] = np.where(sizes == 1, 1.0, self.p)
        return Output(probs=probs)
