"""diabench's loader for Python predictors (sumo-bridge's `PyPredictor` runs this file in
its embedded interpreter): import the user's file or module, make the class once, and
turn an exception into the few lines a user needs to find it."""

import hashlib
import importlib
import importlib.util
import inspect
import json
import os
import sys
import traceback

# User frames kept in an error's traceback tail.
TAIL_FRAMES = 4


def _load_file(path):
    """Imports a .py file by path, once per process: the module is named after a hash of
    the path, so two files called model.py do not collide and a file named by two
    predictor entries is executed once. Its folder goes first on sys.path, so modules
    beside it import."""
    path = os.path.abspath(path)
    folder = os.path.dirname(path)
    if folder not in sys.path:
        sys.path.insert(0, folder)
    stem = os.path.splitext(os.path.basename(path))[0]
    digest = hashlib.sha1(path.encode()).hexdigest()[:12]
    name = f"diabench_user_{stem}_{digest}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"{path} cannot be imported as a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def load(source, is_file, class_name, kwargs_json=None):
    """(instance, its bound predict) for CLASS in a file or an importable module, made
    with the keyword arguments of a JSON object (none when `kwargs_json` is None)."""
    kwargs = json.loads(kwargs_json) if kwargs_json is not None else {}
    if not isinstance(kwargs, dict):
        raise TypeError(f"keyword arguments must be a JSON object, got {type(kwargs).__name__}")
    module = _load_file(source) if is_file else importlib.import_module(source)
    cls = getattr(module, class_name, None)
    if cls is None:
        classes = sorted(
            n for n, v in vars(module).items() if inspect.isclass(v) and not n.startswith("_")
        )
        raise AttributeError(
            f"{source} has no class {class_name!r} (its classes: {', '.join(classes) or 'none'})"
        )
    instance = cls(**kwargs)
    predict = getattr(instance, "predict", None)
    if not callable(predict):
        raise TypeError(f"{class_name} has no method predict(batch)")
    return instance, predict


def batch_type():
    """The Batch dataclass of the installed `diabench` package."""
    from diabench.protocol import Batch

    return Batch


def describe(exc, tb=None):
    """(tail, summary) of an exception: the last user frames of its traceback plus any
    leading lines of the exception text, and one line with the exception and where it
    was raised. Frames of importlib and of this loader are left out. `tb`: the traceback
    when the caller holds it apart from the exception (pyo3 does)."""
    frames = [
        f
        for f in traceback.extract_tb(tb if tb is not None else exc.__traceback__)
        if not f.filename.startswith("<frozen") and f.filename != __file__
    ]
    only = traceback.format_exception_only(type(exc), exc)
    text = "".join(only).rstrip().splitlines() or [type(exc).__name__]
    tail = "".join(traceback.format_list(frames[-TAIL_FRAMES:])) + "\n".join(text[:-1])
    summary = text[-1].strip()
    if frames:
        last = frames[-1]
        summary += f" (at {os.path.basename(last.filename)}:{last.lineno} in {last.name})"
    return tail.rstrip(), summary
