"""diabench driven from Python: generate scenes, run one in the loop, run a suite, gate it.

Each call runs the ``diabench`` command line and reads back what it wrote, so a result
here is the CLI's result, number for number::

    import diabench
    scenes = diabench.generate("t-intersection", regulation="stop", count=2, out="scenes")
    result = diabench.run(scenes[0], predictors=[MyPredictor, "cv", "sgn"], end=60)
    report = diabench.bench("scenarios/suites/ci.toml", predictors=["sgn", MyPredictor],
                            out="results/ci")
    gate = diabench.check(report, "scenarios/suites/ci.baseline.json")

Predictors are the built-in names and ``py:`` strings of ``--predictors``, or Python
objects: a class (made in every worker with no arguments), an instance (pickled, then
unpickled in every worker), or either through :func:`predictor` (a label; a class's
keyword arguments). The harness's workers are other processes, so an object travels by
the import path of its class: a class defined in ``__main__`` (a script run directly, a
notebook cell) or inside a function cannot, and neither can an instance that does not
pickle. :func:`run` and :func:`bench` refuse those before any scene starts, naming why.
Each object's code reaches the harness's cache key (a top-level module's file, a
source-tree package's files, an instance's pickle), so an edit is never answered from the
cache; on a Ray cluster only what ships is accepted (names, files, classes of top-level
module files, installed packages).

The harness is, in this order: ``DIABENCH_BIN`` (a ``diabench`` binary); the extension
module of a pip-installed diabench (``pip install .``, ``make wheel``), run as
``python -m diabench`` on *this* interpreter, so Python predictors import this
environment's packages; the binary beside this interpreter (``make build`` links it into
``.venv/bin``); ``diabench`` on ``PATH``. A binary runs Python predictors on the
interpreter it was built against (``make build``'s ``.venv``).
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import json
import os
import pickle
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

from diabench.report import Report, load_report

__all__ = [
    "CheckResult",
    "CompareResult",
    "HarnessError",
    "PredictorError",
    "PredictorRef",
    "Regression",
    "RunResult",
    "SearchPoint",
    "SearchResult",
    "bench",
    "check",
    "compare",
    "generate",
    "harness_command",
    "predictor",
    "run",
    "search",
]

#: A label the harness accepts (`--predictors LABEL=…`).
_LABEL = re.compile(r"[A-Za-z0-9_-]+")

#: Where a call keeps the files that carry Python predictors to the workers, in its OUT.
_CARRY_DIR = "python-predictors"


class HarnessError(RuntimeError):
    """The harness failed: ``message`` holds its own error lines, ``returncode`` its exit
    code (1 bad input, 3 failed scene runs, 130 stopped), ``command`` what was run."""

    def __init__(self, command: Sequence[str], returncode: int, message: str):
        self.command = list(command)
        self.returncode = returncode
        self.message = message
        super().__init__(f"diabench {command[1] if len(command) > 1 else ''} exited "
                         f"{returncode}: {message}")


class PredictorError(ValueError):
    """A predictor that cannot be handed to the harness; raised before anything runs."""


@dataclass(frozen=True)
class PredictorRef:
    """A Python predictor and its label: a class (made as ``target(**kwargs)`` in every
    worker) or an instance (pickled, and unpickled in every worker)."""

    target: Any
    kwargs: Mapping[str, Any] = field(default_factory=dict, hash=False)
    label: str | None = None


PredictorLike = Union[str, type, PredictorRef, Any]


def predictor(target: Any, *, label: str | None = None, **kwargs: Any) -> PredictorRef:
    """A class made as ``target(**kwargs)`` in every worker, or an instance (no keyword
    arguments: it travels as it is), named ``label`` in the results (default: the class
    name). The keyword arguments must be JSON values (no NaN)."""
    if inspect.isfunction(target) or inspect.ismethod(target) or inspect.isbuiltin(target):
        raise PredictorError(_not_a_function(target))
    cls = target if inspect.isclass(target) else type(target)
    if not callable(getattr(cls, "predict", None)):
        raise PredictorError(f"{cls.__name__} has no method predict(batch)")
    if kwargs and not inspect.isclass(target):
        raise PredictorError(
            f"keyword arguments are for a class; the {cls.__name__} instance travels as it is"
        )
    try:
        json.dumps(kwargs, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise PredictorError(f"{cls.__name__}'s keyword arguments are not JSON values: {e}") from None
    if label is not None:
        _check_label(label)
    return PredictorRef(target, dict(kwargs), label)


def _extension_installed() -> bool:
    """Whether this diabench came from a wheel, with the harness as its extension module."""
    import importlib.util

    return importlib.util.find_spec("diabench._native") is not None


def harness_command() -> list[str]:
    """The command these functions run the harness with (the order is the module's docs)."""
    named = os.environ.get("DIABENCH_BIN")
    if named:
        path = Path(named)
        if not (path.is_file() and os.access(path, os.X_OK)):
            raise HarnessError(["diabench"], 1, f"DIABENCH_BIN={named} is not an executable file")
        return [str(path)]
    if _extension_installed():
        return [sys.executable, "-m", "diabench"]
    beside = Path(sys.executable).parent / "diabench"
    if beside.is_file() and os.access(beside, os.X_OK):
        return [str(beside)]
    found = shutil.which("diabench")
    if found:
        return [found]
    raise HarnessError(
        ["diabench"],
        1,
        "the diabench harness was not found: `pip install .` from a checkout, or run "
        "`make build` in it (it links target/release/diabench into .venv/bin), or set "
        "DIABENCH_BIN to the binary",
    )


# --- predictors to --predictors entries ------------------------------------------------

#: Folders of installed packages: never put before the harness's own venv on its path.
_SITE_DIRS = ("site-packages", "dist-packages")


@dataclass(frozen=True)
class _Entry:
    """One ``--predictors`` entry: its text, its label, a folder of this machine the
    worker imports from (None: none needed), and whether it needs files that only this
    machine has (a pickle in OUT, a source tree), so that a Ray cluster cannot run it."""

    text: str
    label: str
    root: Path | None
    local_only: bool


def _not_a_function(p: Any) -> str:
    return (
        f"{getattr(p, '__qualname__', p)!r} is a function: a predictor is a class (or an "
        "instance of one) with a method predict(batch)"
    )


def _importable(cls: type, what: str) -> tuple[str, Path]:
    """(module name, its file) of a class a worker can import, or a PredictorError
    saying why it cannot."""
    module = getattr(cls, "__module__", None)
    qualname = getattr(cls, "__qualname__", cls.__name__)
    if module in (None, "__main__"):
        raise PredictorError(
            f"{what} is defined in __main__ (a script run directly or a notebook cell): "
            "diabench's workers are other processes and import a predictor by its module; "
            "put the class in a .py file and import it from there, or pass "
            "'py:FILE.py:CLASS'"
        )
    if "<locals>" in qualname or "." in qualname:
        raise PredictorError(
            f"{what} is defined inside {qualname.rsplit('.', 1)[0]}: workers import a "
            "predictor by module and name, so it must be a module's top-level class"
        )
    file = getattr(sys.modules.get(module), "__file__", None)
    if file is None:
        raise PredictorError(f"{what}: its module {module} has no file to import from")
    return module, Path(file).resolve()


def _import_root(module: str, file: Path) -> Path:
    """The folder ``module`` imports from (the one above its top package)."""
    root = file.parent
    for _ in range(module.count(".") + (1 if file.name == "__init__.py" else 0)):
        root = root.parent
    return root


def _tree_digest(root: Path, top: str) -> str:
    """The digest of every .py file of the top-level package ``top`` under ``root`` (names
    and contents), so an edit anywhere in a source-tree package changes the cache key."""
    h = hashlib.sha256()
    for f in sorted((root / top).rglob("*.py")):
        h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def _carry_file(out: Path, name: str, data: bytes) -> Path:
    folder = out / _CARRY_DIR
    folder.mkdir(parents=True, exist_ok=True)
    path = (folder / name).resolve()
    if ":" in str(path) or "," in str(path):
        raise PredictorError(
            f"{path}: a path with ':' or ',' cannot go in a --predictors entry; "
            "choose an out folder without them"
        )
    path.write_bytes(data)
    return path


def _json_bytes(value: Any) -> bytes:
    return json.dumps(value, sort_keys=True, allow_nan=False).encode()


def _class_entry(cls: type, label: str, kwargs: Mapping[str, Any], out: Path) -> _Entry:
    """How a class reaches the workers, so that an edit is never served a stale result
    from the cache (which hashes files named in an entry, and names modules only):
    - a top-level module's .py file by its path (hashed and shipped to Ray nodes);
    - an installed package's class by module name (installed alike on every node);
    - a source-tree package's class through ``diabench.travel.Imported``, with the
      package's digest in its keyword arguments and its folder on ``PYTHONPATH``."""
    module, file = _importable(cls, f"class {cls.__name__}")
    root = _import_root(module, file)
    installed = root.name in _SITE_DIRS
    top_level_file = "." not in module and file.suffix == ".py" and not installed
    if top_level_file or installed:
        source = file if top_level_file else module
        tail = f":{_carry_file(out, f'{label}.kwargs.json', _json_bytes(kwargs))}" if kwargs else ""
        return _Entry(f"{label}=py:{source}:{cls.__name__}{tail}", label, None, False)
    carried = {
        "module": module,
        "name": cls.__name__,
        "kwargs": dict(kwargs),
        "source": _tree_digest(root, module.split(".")[0]),
    }
    kw = _carry_file(out, f"{label}.kwargs.json", _json_bytes(carried))
    return _Entry(f"{label}=py:diabench.travel:Imported:{kw}", label, root, True)


def _instance_entry(p: Any, label: str, out: Path) -> _Entry:
    """An instance, pickled into OUT; the workers' ``diabench.travel.Unpickled`` loads it.
    The pickle's name is its digest and its class's file digest goes beside it, so the
    harness's cache key (which hashes the keyword-argument file) changes with either.
    Only this machine has the pickle."""
    cls = type(p)
    module, file = _importable(cls, f"{cls.__name__} (the class of an instance)")
    try:
        data = pickle.dumps(p, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as e:  # pickle raises several kinds; each means the same here
        raise PredictorError(
            f"the {cls.__name__} instance cannot travel to diabench's workers (it does not "
            f"pickle: {e}); pass its class, or diabench.predictor(Class, **kwargs)"
        ) from e
    pkl = _carry_file(out, f"{label}-{hashlib.sha256(data).hexdigest()[:16]}.pickle", data)
    carried = {"path": str(pkl), "class_source": hashlib.sha256(file.read_bytes()).hexdigest()}
    kw = _carry_file(out, f"{label}.kwargs.json", _json_bytes(carried))
    # The class is imported by module name when the pickle loads: the worker needs its root.
    root = _import_root(module, file)
    return _Entry(
        f"{label}=py:diabench.travel:Unpickled:{kw}",
        label,
        None if root.name in _SITE_DIRS else root,
        True,
    )


def _entry(p: PredictorLike, out: Path) -> _Entry:
    """The ``--predictors`` entry of one predictor."""
    if isinstance(p, str):
        return _Entry(p, _string_label(p), None, False)
    ref = p if isinstance(p, PredictorRef) else predictor(p)
    cls = ref.target if inspect.isclass(ref.target) else type(ref.target)
    label = ref.label or cls.__name__
    if ref.label is None and not _LABEL.fullmatch(label):
        raise PredictorError(
            f"the class name {label!r} is not a label the harness takes (letters, digits, "
            "'-', '_'): give one, diabench.predictor(obj, label=...)"
        )
    if inspect.isclass(ref.target):
        return _class_entry(ref.target, label, ref.kwargs, out)
    return _instance_entry(ref.target, label, out)


def _string_label(entry: str) -> str:
    """The name the harness gives a ``--predictors`` string (``PredictorSpec::name``): its
    label, a ``py:`` entry's class, else the kind before any ``:``."""
    if "=" in entry:
        return entry.split("=", 1)[0].strip()
    parts = entry.strip().split(":")
    return parts[2] if parts[0] == "py" and len(parts) > 2 else parts[0]


def _check_label(label: str) -> None:
    if not _LABEL.fullmatch(label):
        raise PredictorError(f"predictor label {label!r} must be letters, digits, '-' or '_'")


def _is_one_predictor(p: Any) -> bool:
    return (
        isinstance(p, (str, PredictorRef))
        or inspect.isclass(p)
        or callable(getattr(p, "predict", None))
    )


def _predictor_args(
    predictors: Any, out: Path, remote: bool = False
) -> tuple[list[str], list[Path]]:
    """The ``--predictors`` argument and the folders the workers import from. ``remote``
    (a Ray cluster): the workers may be on other machines, which receive the files named
    on the command line but not this machine's folders, so what needs those (an
    instance's pickle, a source-tree package) is refused."""
    if predictors is None:
        return [], []
    listed = [predictors] if _is_one_predictor(predictors) else list(predictors)
    entries: list[_Entry] = []
    for p in listed:
        e = _entry(p, out)
        if remote and e.local_only:
            raise PredictorError(
                f"{e.label} needs files only this machine has (an instance's pickle in OUT, "
                "or a package imported from a source tree), which Ray's other nodes do not "
                "get: pass a class from a top-level module file (it is shipped), or install "
                "its package on every node"
            )
        if "," in e.text:
            raise PredictorError(f"{e.label}: a path with ',' cannot go in a --predictors entry")
        if any(e.label == other.label for other in entries):
            raise PredictorError(
                f"predictor {e.label!r} is listed twice: give one a label, "
                "diabench.predictor(obj, label=...)"
            )
        entries.append(e)
    if not entries:
        raise PredictorError("predictors is empty: name at least one, or leave it out")
    roots = list(dict.fromkeys(e.root for e in entries if e.root is not None))
    return ["--predictors", ",".join(e.text for e in entries)], roots


# --- running the harness ---------------------------------------------------------------


def _harness(args: Sequence[str], *, progress: bool, import_roots: Sequence[Path] = (),
             ok_codes: Sequence[int] = (0,)) -> subprocess.CompletedProcess[str]:
    """Runs the harness; its stderr (progress, warnings) goes to this process's
    ``sys.stderr`` line by line when ``progress`` (so a notebook shows it), and is kept
    for the error. Raises HarnessError on an exit code outside ``ok_codes``."""
    command = [*harness_command(), *map(str, args)]
    env = dict(os.environ)
    if import_roots:
        paths = [str(r) for r in import_roots]
        if env.get("PYTHONPATH"):
            paths.append(env["PYTHONPATH"])
        env["PYTHONPATH"] = os.pathsep.join(paths)
    with (
        tempfile.TemporaryFile("w+", encoding="utf-8", errors="replace") as out,
        subprocess.Popen(command, stdout=out, stderr=subprocess.PIPE, env=env,
                         encoding="utf-8", errors="replace") as proc,
    ):
        lines = []
        assert proc.stderr is not None
        try:
            for line in proc.stderr:
                lines.append(line)
                if progress:
                    sys.stderr.write(line)
                    sys.stderr.flush()
            code = proc.wait()
        except BaseException:
            _stop(proc)
            raise
        out.seek(0)
        stdout = out.read()
    stderr = "".join(lines)
    if code not in ok_codes:
        raise HarnessError(command, code, _error_lines(stderr) or stdout.strip())
    return subprocess.CompletedProcess(command, code, stdout, stderr)


def _stop(proc: subprocess.Popen[str]) -> None:
    """Ctrl-C (or any exception) while the harness runs: SIGTERM, as a terminal's stop
    would (``bench`` then ends its workers, keeps what finished and writes a partial
    report), reading its stderr so it cannot block on a full pipe; killed if it has not
    ended within a minute."""
    proc.terminate()
    try:
        proc.communicate(timeout=60)
    except BaseException:
        proc.kill()
        proc.wait()


def _error_lines(stderr: str) -> str:
    """The harness's own error lines (``error: …`` and what follows), else its last lines."""
    lines = stderr.strip().splitlines()
    for i, line in enumerate(lines):
        if line.startswith("error"):
            return "\n".join(lines[i:])
    return "\n".join(lines[-5:])


def _out_dir(out: str | os.PathLike[str] | None, prefix: str) -> Path:
    if out is None:
        return Path(tempfile.mkdtemp(prefix=f"diabench-{prefix}-"))
    path = Path(out)
    path.mkdir(parents=True, exist_ok=True)
    return path


# --- the API ---------------------------------------------------------------------------


def generate(family: str, regulation: str | Sequence[str] | None = None, *, seed: int = 0,
             count: int = 1, out: str | os.PathLike[str] | None = None,
             progress: bool = True) -> list[Path]:
    """Generates ``count`` validated scenes per regulation of ``family`` (roundabout,
    t-intersection, cross, merge; every regulation when ``regulation`` is None) into
    ``out`` (a new temporary folder when None); returns their folders, in order."""
    folder = _out_dir(out, "scenes")
    args = ["generate", "--family", family, "--seed", str(seed), "--count", str(count),
            "--out", str(folder)]
    regulations = [regulation] if isinstance(regulation, str) else list(regulation or [])
    for r in regulations:
        args += ["--regulation", r]
    done = _harness(args, progress=progress)
    return [Path(line) for line in done.stdout.splitlines() if line.strip()]


@dataclass(frozen=True)
class RunResult:
    """One scene run: its folder, the insertion events (events.jsonl), and with predictors
    the scene's scores as a :class:`Report` (metrics.json's ``report``: rows over all
    horizons and by horizon, one run so no intervals) with the run's sums (``run``) and
    its timing."""

    out: Path
    events: list[dict[str, Any]]
    report: Report | None
    run: dict[str, Any] | None
    timing: dict[str, Any] | None

    @property
    def predictors(self) -> list[str]:
        """The predictors scored, in the report's order (empty without predictors)."""
        return self.report.predictors() if self.report is not None else []

    def scores(self, predictor: str) -> dict[str, float]:
        """One predictor's metrics over the whole run, by name."""
        if self.report is None:
            raise KeyError(f"{predictor!r}: this run had no predictors")
        if predictor not in self.predictors:
            raise KeyError(f"{predictor!r} was not scored here (scored: {', '.join(self.predictors)})")
        return {name: v.value for name, v in self.report.row(predictor).metrics.items()}


def run(scene: str | os.PathLike[str], predictors: Iterable[PredictorLike] | PredictorLike | None = None,
        *, end: float | None = None, seed: int | None = None,
        out: str | os.PathLike[str] | None = None, predict_timeout: float | None = None,
        progress: bool = True) -> RunResult:
    """Runs one scene folder in the loop, asking every predictor each step; ``out`` is a
    new temporary folder when None (kept: ``result.out``). ``seed`` (SUMO's) only without
    predictors: a scored run keeps the scene's own seed, as ``bench`` does."""
    if seed is not None and predictors is not None:
        raise ValueError("run: seed is for runs without predictors (a scored run keeps the scene's seed)")
    if predict_timeout is not None and predictors is None:
        raise ValueError("run: predict_timeout needs predictors")
    folder = _out_dir(out, "run")
    predictor_args, roots = _predictor_args(predictors, folder)
    # A reused folder must not hand back an earlier run's files.
    for name in ("events.jsonl", "metrics.json", "timing.json"):
        (folder / name).unlink(missing_ok=True)
    args = ["run", "--scenario", str(scene), "--out", str(folder), *predictor_args]
    if end is not None:
        args += ["--end", str(end)]
    if seed is not None:
        args += ["--seed", str(seed)]
    if predict_timeout is not None:
        args += ["--predict-timeout", str(predict_timeout)]
    _harness(args, progress=progress, import_roots=roots)
    events_file = folder / "events.jsonl"
    events = [json.loads(line) for line in events_file.read_text().splitlines() if line.strip()]
    metrics = _json_or_none(folder / "metrics.json")
    report = Report(metrics["report"], folder / "metrics.json") if metrics else None
    return RunResult(folder, events, report, metrics["run"] if metrics else None,
                     _json_or_none(folder / "timing.json"))


def _json_or_none(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.exists() else None


def bench(suite: str | os.PathLike[str],
          predictors: Iterable[PredictorLike] | PredictorLike | None = None, *,
          out: str | os.PathLike[str], jobs: int | None = None, resume: bool = False,
          ray: str | None = None, end: float | None = None,
          predict_timeout: float | None = None, task_timeout: float | None = None,
          cache: bool = True, progress: bool = True) -> Report:
    """Runs a suite end to end (``diabench bench``) into ``out`` and returns its report.
    A run whose scenes partly failed (exit 3) still returns its report; read
    ``report.failed_runs``. ``ray``: ``--ray``'s address (``local``, ``auto`` or
    ``HOST:PORT``); on a cluster only predictors that ship (names, ``py:`` files, classes
    of top-level module files, installed packages) are accepted. ``end``,
    ``predict_timeout``, ``task_timeout``: the flags of the same names; ``cache=False``
    is ``--no-cache``. (Shards are the CLI's: ``diabench bench --shard`` and
    ``diabench report``.)"""
    folder = _out_dir(out, "bench")
    predictor_args, roots = _predictor_args(predictors, folder, remote=ray not in (None, "local"))
    args = ["bench", "--suite", str(suite), "--out", str(folder), *predictor_args]
    for flag, value in (("--jobs", jobs), ("--ray", ray), ("--end", end),
                        ("--predict-timeout", predict_timeout),
                        ("--task-timeout", task_timeout)):
        if value is not None:
            args += [flag, str(value)]
    if resume:
        args.append("--resume")
    if not cache:
        args.append("--no-cache")
    started = time.time()
    done = _harness(args, progress=progress, import_roots=roots, ok_codes=(0, 3))
    report = folder / "report.json"
    if not report.exists() or report.stat().st_mtime < started - 1:
        # Never hand back an earlier run's report from a reused folder.
        raise HarnessError(done.args, done.returncode, f"{report}: the run wrote no report")
    return load_report(folder)


@dataclass(frozen=True)
class Regression:
    """One metric of one results row worse than the baseline by more than the tolerance:
    ``row`` is "predictor / family / regulation / horizon", ``excess`` how many
    tolerances past it (None: the row is missing or the value is not a number)."""

    row: str
    text: str
    excess: float | None


@dataclass(frozen=True)
class CheckResult:
    """The gate's outcome (``diabench check --json``): ``ok`` when the reports are
    comparable and nothing regressed; ``differences`` what makes them incomparable
    (suite, seed, extraction settings, --end); ``regressions`` worst first."""

    ok: bool
    comparable: bool
    compared: int
    tolerance: float
    differences: list[dict[str, Any]]
    regressions: list[Regression]

    def __bool__(self) -> bool:
        return self.ok


@contextlib.contextmanager
def _report_file(report: Report | str | os.PathLike[str]) -> Iterator[Path]:
    """A report.json for the harness to read: a path as given (a bench folder's
    report.json), a Report as its own JSON in a temporary file (what the object holds,
    whatever its file says now), removed afterwards."""
    if not isinstance(report, Report):
        path = Path(report)
        yield path / "report.json" if path.is_dir() else path
        return
    fd, name = tempfile.mkstemp(prefix="diabench-report-", suffix=".json")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(report.raw, f)
        yield Path(name)
    finally:
        os.unlink(name)


def check(report: Report | str | os.PathLike[str], baseline: Report | str | os.PathLike[str],
          tolerance: float = 0.02) -> CheckResult:
    """The CI gate of ``report`` against ``baseline`` (each a Report, a report.json or a
    bench output folder), as data; the same rule as ``diabench check``."""
    with _report_file(report) as r, _report_file(baseline) as b:
        done = _harness(["check", "--json", "--report", str(r), "--baseline", str(b),
                         "--tolerance", str(tolerance)], progress=False, ok_codes=(0, 1))
    try:
        raw = json.loads(done.stdout)
    except json.JSONDecodeError:
        # Exit 1 without JSON is an input error (an unreadable file), said on stderr.
        raise HarnessError(done.args, done.returncode, _error_lines(done.stderr)) from None
    return CheckResult(
        ok=raw["ok"],
        comparable=raw["comparable"],
        compared=raw["compared"],
        tolerance=raw["tolerance"],
        differences=raw["differences"],
        regressions=[Regression(r["row"], r["text"], r["excess"]) for r in raw["regressions"]],
    )


@dataclass(frozen=True)
class CompareResult:
    """``diabench compare`` as data (its compare.json, in ``raw``): whether the reports
    are comparable and, if not, what differs (``not_comparable``); what else differs in
    how they were made (``also_different``: predictors, models, binaries); for two
    reports the per-metric differences B − A beyond their intervals (``differences``)
    and the tally of all metrics; for more, ``leaderboards``. ``out`` holds compare.md,
    compare.json and compare.html."""

    comparable: bool
    not_comparable: list[str]
    also_different: list[str]
    differences: list[dict[str, Any]]
    tally: dict[str, int]
    leaderboards: list[dict[str, Any]]
    raw: dict[str, Any]
    out: Path

    @property
    def markdown(self) -> str:
        """compare.md, the text ``diabench compare`` prints."""
        return (self.out / "compare.md").read_text()


def _compare_input(report: Report | str | os.PathLike[str]) -> Path | None:
    """A bench output folder where there is one (its runs/ give paired intervals), a
    report file, or None for a Report read from elsewhere (passed as its JSON)."""
    if not isinstance(report, Report):
        return Path(report)
    if report.path is not None and report.path.name == "report.json":
        return report.path.parent
    return None


def compare(*reports: Report | str | os.PathLike[str], out: str | os.PathLike[str] | None = None
            ) -> CompareResult:
    """Reports side by side (``diabench compare``): the first is A, every other is
    compared with it. Each is a Report, a bench output folder (its runs pair with the
    other's by scene, for paired intervals) or a report.json file. ``out``: where
    compare.md/json/html go (a new temporary folder when None)."""
    if len(reports) < 2:
        raise ValueError("compare needs two reports or more")
    folder = _out_dir(out, "compare")
    file = folder / "compare.json"
    file.unlink(missing_ok=True)  # a reused folder must not hand back an earlier result
    with contextlib.ExitStack() as stack:
        paths = [
            str(_compare_input(r) or stack.enter_context(_report_file(r))) for r in reports
        ]
        done = _harness(["compare", *paths, "--out", str(folder)], progress=False,
                        ok_codes=(0, 1))
    if not file.exists():
        # Exit 1 without compare.json: an input it could not read, said on stderr.
        raise HarnessError(done.args, done.returncode, _error_lines(done.stderr))
    raw = json.loads(file.read_text())
    pairwise = raw.get("pairwise") or {}
    return CompareResult(
        comparable=raw["comparable"],
        not_comparable=list(raw.get("not_comparable") or []),
        also_different=list(raw.get("also_different") or []),
        differences=list(pairwise.get("differences") or []),
        tally=dict(pairwise.get("tally") or {}),
        leaderboards=list(raw.get("leaderboards") or []),
        raw=raw,
        out=folder,
    )


# --- stress search ---------------------------------------------------------------------


@dataclass(frozen=True)
class SearchPoint:
    """One evaluated point of a search (an entry of search.json's ``evaluations``):
    its parameter ``values`` (dimension name → value; the regulation among them), its
    scenes, the objective pooled over them and per scene with a t ``interval`` over
    scenes (None with one scene), whether it is a ``failure`` (objective ≥ threshold),
    the ``errors`` of scenes that never validated (then no objective), the ``replay``
    commands, and a ``mispredicted`` frame of the target (scene, vehicle, time, true and
    predicted DIA) where one was found."""

    index: int
    batch: int
    values: dict[str, Any]
    objective: float | None
    interval: tuple[float, float] | None
    per_scene: list[float]
    failure: bool
    scenes: list[str]
    errors: list[str]
    replay: list[str]
    mispredicted: dict[str, Any] | None
    spec_file: str

    @staticmethod
    def _from_json(p: Mapping[str, Any]) -> SearchPoint:
        interval = p.get("interval")
        return SearchPoint(
            index=int(p["index"]), batch=int(p["batch"]), values=dict(p["values"]),
            objective=p.get("objective"),
            interval=(float(interval[0]), float(interval[1])) if interval else None,
            per_scene=[float(v) for v in p.get("per_scene", [])],
            failure=bool(p["failure"]), scenes=list(p.get("scenes", [])),
            errors=list(p.get("errors", [])), replay=list(p.get("replay", [])),
            mispredicted=p.get("mispredicted"), spec_file=str(p["spec_file"]),
        )


@dataclass(frozen=True)
class SearchResult:
    """A finished ``diabench search`` (its OUT and search.json as ``record``): the points
    in the order they were evaluated, the failures worst first, the per-dimension
    breakdown, and :meth:`replay` to re-run one point and compare its objective."""

    out: Path
    record: dict[str, Any]

    @property
    def points(self) -> list[SearchPoint]:
        return [SearchPoint._from_json(p) for p in self.record["evaluations"]]

    @property
    def failures(self) -> list[SearchPoint]:
        """The failing points, worst (largest objective) first."""
        failing = [p for p in self.points if p.failure]
        return sorted(failing, key=lambda p: (-(p.objective or 0.0), p.index))

    @property
    def objective(self) -> str:
        return str(self.record["objective"])

    @property
    def threshold(self) -> float:
        return float(self.record["threshold"])

    @property
    def target(self) -> str:
        return str(self.record["target"])

    @property
    def breakdown(self) -> list[dict[str, Any]]:
        """Failure rates per dimension and value (or bin), with Wilson intervals."""
        return list(self.record["breakdown"])

    def table(self) -> list[dict[str, Any]]:
        """One flat row per point: index, batch, every dimension's value, objective,
        interval bounds, failure (for ``pandas.DataFrame(result.table())``)."""
        rows = []
        for p in self.points:
            low, high = p.interval if p.interval else (None, None)
            rows.append({"index": p.index, "batch": p.batch, **p.values,
                         "objective": p.objective, "low": low, "high": high,
                         "failure": p.failure})
        return rows

    def to_pandas(self) -> Any:
        import pandas  # optional: only this method needs it

        return pandas.DataFrame(self.table())

    def replay(self, index: int, *, progress: bool = True) -> float | None:
        """Re-runs point ``index`` from its spec without the cache (``diabench search
        --replay``) and returns its objective; raises HarnessError if it differs from
        the recorded one (the CLI's exit 1)."""
        done = _harness(["search", "--replay", str(self.out / "search.json"),
                         "--point", str(index)], progress=progress)
        found = re.search(r"= (\S+) \(recorded", done.stdout)
        if found is None:
            raise HarnessError(done.args, done.returncode,
                               f"unexpected replay output: {done.stdout.strip()}")
        value = float(found.group(1))
        return value if value == value else None  # NaN: no objective


def search(space: str | os.PathLike[str],
           predictors: Iterable[PredictorLike] | PredictorLike = "sgn", *,
           out: str | os.PathLike[str], target: str | None = None,
           objective: str | None = None, reference: str | None = None,
           threshold: float | None = None, sampler: str | None = None,
           budget: int | None = None, batch: int | None = None,
           seeds_per_point: int | None = None, seed: int = 0, jobs: int | None = None,
           ray: str | None = None, end: float | None = None, cache: bool = True,
           progress: bool = True) -> SearchResult:
    """Searches a space (``diabench search``; scenarios/search/ has one per family) for
    points where ``target`` fails, into ``out``; returns its search.json as a
    :class:`SearchResult`. Settings left None take the space's ``[search]`` table
    (``objective``: error-rate, nll, skill-over-prior or gap-to-reference with
    ``reference``; ``sampler``: random, halton, cross-entropy or gp). Predictors are
    given as for :func:`bench`; ``target`` is a label among them (default: the space's,
    else the first)."""
    folder = _out_dir(out, "search")
    predictor_args, roots = _predictor_args(predictors, folder, remote=ray not in (None, "local"))
    args = ["search", "--space", str(space), "--out", str(folder), *predictor_args,
            "--seed", str(seed)]
    for flag, value in (("--target", target), ("--objective", objective),
                        ("--reference", reference), ("--threshold", threshold),
                        ("--sampler", sampler), ("--budget", budget), ("--batch", batch),
                        ("--seeds-per-point", seeds_per_point), ("--jobs", jobs),
                        ("--ray", ray), ("--end", end)):
        if value is not None:
            args.append(f"{flag}={value}")  # one word: a negative threshold is no flag
    if not cache:
        args.append("--no-cache")
    started = time.time()
    done = _harness(args, progress=progress, import_roots=roots)
    record = folder / "search.json"
    if not record.exists() or record.stat().st_mtime < started - 1:
        raise HarnessError(done.args, done.returncode, f"{record}: the search wrote no search.json")
    return SearchResult(folder, json.loads(record.read_text()))
