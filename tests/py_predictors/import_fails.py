"""A predictor file whose import fails (tests/py_predictor.rs)."""

import diabench_no_such_module  # noqa: F401


class Never:
    def predict(self, batch):
        return None
