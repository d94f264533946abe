"""A predictor that does (almost) nothing: uniform probabilities, no mixture.

What it costs in the loop is the plug-in's own cost (building the batch, one Python
call, checking the answer) — the figure in README's speed table.
"""

import numpy as np

from diabench import Batch, Output


class NoOp:
    def predict(self, batch: Batch) -> Output:
        sizes = batch.sizes()
        return Output(probs=np.repeat(1.0 / sizes, sizes))
