"""diabench driven from Python: generate scenes, run one in the loop, run a suite, gate it.

Each call runs the ``diabench`` harness binary and reads back what it wrote, so a result
here is the CLI's result, number for number::

    import diabench
    scenes = diabench.generate("t-intersection", regulation="stop", count=2, out="scenes")
    result = diabench.run(scenes[0], predictors=[MyPredictor, "cv", "sgn"], end=60)
    report = diabench.bench("scenarios/suites/ci.toml", predictors=["sgn", MyPredictor],
                            out="results/ci")
    gate = diabench.check(report, "scenarios/suites/ci.baseline.json")

Predictors are the built-in names and ``py:`` strings of ``--predictors``, or Python
objects: a class (made in every worker with no arguments), :func:`predictor` (a class
with its keyword arguments and a label), or an instance (pickled, then unpickled in every
worker). The harness's workers are other processes, so an object travels by the import
path of its class: a class defined in ``__main__`` (a script run directly, a notebook
cell) or inside a function cannot, and neither can an instance that does not pickle.
:func:`run` and :func:`bench` refuse those before any scene starts, naming why.

The harness is found as ``DIABENCH_BIN``, else ``diabench`` beside this interpreter
(``make build`` links it into ``.venv/bin``), else ``diabench`` on ``PATH``. It runs
Python predictors on the interpreter it was built against (``make build``'s ``.venv``),
so their imports must resolve there.
"""

from __future__ import annotations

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
from collections.abc import Iterable, Mapping, Sequence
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
    "bench",
    "check",
    "compare",
    "generate",
    "harness_binary",
    "predictor",
    "run",
]

#: A label the harness accepts (`--predictors LABEL=…`).
_LABEL = re.compile(r"^[A-Za-z0-9_-]+$")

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
    """A Python predictor class with the keyword arguments each worker makes it with."""

    cls: type
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    label: str | None = None


PredictorLike = Union[str, type, PredictorRef, object]


def predictor(cls: type, *, label: str | None = None, **kwargs: Any) -> PredictorRef:
    """``cls`` made as ``cls(**kwargs)`` in every worker, named ``label`` in the results
    (default: the class name). The keyword arguments must be JSON values."""
    if not inspect.isclass(cls):
        raise PredictorError(f"diabench.predictor takes a class, got {type(cls).__name__}")
    try:
        json.dumps(kwargs)
    except (TypeError, ValueError) as e:
        raise PredictorError(f"{cls.__name__}'s keyword arguments are not JSON values: {e}")
    return PredictorRef(cls, dict(kwargs), label)


def harness_binary() -> Path:
    """The ``diabench`` binary these functions run (see the module's docs for the order)."""
    named = os.environ.get("DIABENCH_BIN")
    if named:
        path = Path(named)
        if not (path.is_file() and os.access(path, os.X_OK)):
            raise HarnessError(["diabench"], 1, f"DIABENCH_BIN={named} is not an executable file")
        return path
    beside = Path(sys.executable).parent / "diabench"
    if beside.is_file() and os.access(beside, os.X_OK):
        return beside
    found = shutil.which("diabench")
    if found:
        return Path(found)
    raise HarnessError(
        ["diabench"],
        1,
        "the diabench harness binary was not found: run `make build` in the repository "
        "(it links target/release/diabench into .venv/bin) or set DIABENCH_BIN to it",
    )


# --- predictors to --predictors entries ------------------------------------------------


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


def _import_root(module: str, file: Path) -> Path | None:
    """The folder a worker must have on its path to import ``module`` from ``file``; None
    for an installed package (a site-packages folder of this interpreter must not go
    before the harness's own venv: its numpy may be another build)."""
    root = file.parent
    for _ in range(module.count(".") + (1 if file.name == "__init__.py" else 0)):
        root = root.parent
    if root.name in ("site-packages", "dist-packages"):
        return None
    return root


def _class_entry(cls: type, label: str, kwargs_file: Path | None) -> tuple[str, Path | None]:
    """A top-level module goes by its file, which the harness hashes into the cache key and
    the run's provenance, so an edit is never served a stale result; a package's module
    goes by name (the harness names it, as for ``py:MODULE:CLASS``) with the folder it
    imports from."""
    module, file = _importable(cls, f"class {cls.__name__}")
    tail = f":{kwargs_file}" if kwargs_file is not None else ""
    if "." not in module and file.name != "__init__.py":
        return f"{label}=py:{file}:{cls.__name__}{tail}", None
    return f"{label}=py:{module}:{cls.__name__}{tail}", _import_root(module, file)


def _carry_file(out: Path, name: str, data: bytes) -> Path:
    folder = out / _CARRY_DIR
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_bytes(data)
    return path.resolve()


def _entry(p: PredictorLike, out: Path) -> tuple[str, Path | None]:
    """(the --predictors entry, a folder the worker must import from) of one predictor."""
    if isinstance(p, str):
        return p, None
    if isinstance(p, PredictorRef):
        label = p.label or p.cls.__name__
        _check_label(label)
        kw = (
            _carry_file(out, f"{label}.kwargs.json", json.dumps(p.kwargs, sort_keys=True).encode())
            if p.kwargs
            else None
        )
        return _class_entry(p.cls, label, kw)
    if inspect.isclass(p):
        return _entry(PredictorRef(p), out)
    if inspect.isfunction(p) or inspect.ismethod(p) or inspect.isbuiltin(p):
        raise PredictorError(
            f"{getattr(p, '__qualname__', p)!r} is a function: a predictor is a class (or "
            "an instance of one) with a method predict(batch)"
        )
    return _instance_entry(p, out)


def _instance_entry(p: object, out: Path) -> tuple[str, Path | None]:
    """An instance, pickled into OUT; the workers' ``diabench.travel.Unpickled`` loads it.
    The pickle's name is its digest and its class's file digest goes beside it, so the
    harness's cache key (which hashes the keyword-argument file) changes with either."""
    cls = type(p)
    if not callable(getattr(p, "predict", None)):
        raise PredictorError(f"{cls.__name__} instance has no method predict(batch)")
    module, file = _importable(cls, f"{cls.__name__} (the class of an instance)")
    try:
        data = pickle.dumps(p, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as e:  # pickle raises several kinds; each means the same here
        raise PredictorError(
            f"the {cls.__name__} instance cannot travel to diabench's workers (it does not "
            f"pickle: {e}); pass its class, or diabench.predictor(Class, **kwargs)"
        ) from e
    label = cls.__name__
    _check_label(label)
    pkl = _carry_file(out, f"{label}-{hashlib.sha256(data).hexdigest()[:16]}.pickle", data)
    kwargs = {"path": str(pkl), "class_source": hashlib.sha256(file.read_bytes()).hexdigest()}
    kw = _carry_file(out, f"{label}.kwargs.json", json.dumps(kwargs, sort_keys=True).encode())
    # The class is imported by module name when the pickle loads: the worker needs its root.
    return f"{label}=py:diabench.travel:Unpickled:{kw}", _import_root(module, file)


def _check_label(label: str) -> None:
    if not _LABEL.match(label):
        raise PredictorError(f"predictor label {label!r} must be letters, digits, '-' or '_'")


def _predictor_args(
    predictors: Iterable[PredictorLike] | None, out: Path, remote: bool = False
) -> tuple[list[str], list[Path]]:
    """The ``--predictors`` argument and the folders the workers import from. ``remote``
    (a Ray cluster): the workers may be on other machines, which receive the files named
    on the command line but not this machine's folders, so what travels by a folder here
    (an instance's pickle, a package's class imported from a source tree) is refused."""
    if predictors is None:
        return [], []
    if isinstance(predictors, (str, PredictorRef)) or inspect.isclass(predictors):
        predictors = [predictors]
    entries: list[str] = []
    roots: list[Path] = []
    for p in predictors:
        entry, root = _entry(p, out)
        if remote and root is not None:
            raise PredictorError(
                f"{entry.split('=', 1)[0]} travels by this machine's folder {root} (an "
                "instance's pickle or a package imported from a source tree), which Ray's "
                "other nodes do not have: pass a class from a top-level module file (it is "
                "shipped), or install its package on every node"
            )
        entries.append(entry)
        if root is not None and root not in roots:
            roots.append(root)
    if not entries:
        raise PredictorError("predictors is empty: name at least one, or leave it out")
    return ["--predictors", ",".join(entries)], roots


# --- running the harness ---------------------------------------------------------------


def _harness(args: Sequence[str], *, progress: bool, import_roots: Sequence[Path] = (),
             ok_codes: Sequence[int] = (0,)) -> subprocess.CompletedProcess[str]:
    """Runs the harness; its stderr (progress, warnings) goes to this process's
    ``sys.stderr`` line by line when ``progress`` (so a notebook shows it), and is kept
    for the error. Raises HarnessError on an exit code outside ``ok_codes``."""
    command = [str(harness_binary()), *map(str, args)]
    env = dict(os.environ)
    if import_roots:
        paths = [str(r) for r in import_roots]
        if env.get("PYTHONPATH"):
            paths.append(env["PYTHONPATH"])
        env["PYTHONPATH"] = os.pathsep.join(paths)
    with (
        tempfile.TemporaryFile("w+") as out,
        subprocess.Popen(command, stdout=out, stderr=subprocess.PIPE, text=True, env=env) as proc,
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
            # Ctrl-C here: stop the harness the way a terminal would (it ends its workers,
            # keeps what finished and writes a partial report), then re-raise.
            proc.terminate()
            proc.wait()
            raise
        out.seek(0)
        stdout = out.read()
    stderr = "".join(lines)
    if code not in ok_codes:
        raise HarnessError(command, code, _error_lines(stderr) or stdout.strip())
    return subprocess.CompletedProcess(command, code, stdout, stderr)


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


def run(scene: str | os.PathLike[str], predictors: Iterable[PredictorLike] | None = None, *,
        end: float | None = None, seed: int | None = None,
        out: str | os.PathLike[str] | None = None, predict_timeout: float | None = None,
        progress: bool = True) -> RunResult:
    """Runs one scene folder in the loop, asking every predictor each step; ``out`` is a
    new temporary folder when None (kept: ``result.out``)."""
    folder = _out_dir(out, "run")
    predictor_args, roots = _predictor_args(predictors, folder)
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


def bench(suite: str | os.PathLike[str], predictors: Iterable[PredictorLike] | None = None, *,
          out: str | os.PathLike[str], jobs: int | None = None, resume: bool = False,
          ray: str | None = None, extra_args: Sequence[str] = (),
          progress: bool = True) -> Report:
    """Runs a suite end to end (``diabench bench``) into ``out`` and returns its report.
    A run whose scenes partly failed (exit 3) still returns its report; read
    ``report.failed_runs``. ``ray``: ``--ray``'s address (``local``, ``auto`` or
    ``HOST:PORT``); on a cluster only predictors that ship (names, ``py:`` files, classes
    of top-level module files, installed packages) are accepted."""
    folder = _out_dir(out, "bench")
    predictor_args, roots = _predictor_args(predictors, folder, remote=ray not in (None, "local"))
    args = ["bench", "--suite", str(suite), "--out", str(folder), *predictor_args]
    if jobs is not None:
        args += ["--jobs", str(jobs)]
    if resume:
        args.append("--resume")
    if ray is not None:
        args += ["--ray", ray]
    args += list(extra_args)
    _harness(args, progress=progress, import_roots=roots, ok_codes=(0, 3))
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


def _report_file(report: Report | str | os.PathLike[str]) -> Path:
    if isinstance(report, Report):
        if report.path is not None:
            return report.path
        fd, name = tempfile.mkstemp(prefix="diabench-report-", suffix=".json")
        with os.fdopen(fd, "w") as f:
            json.dump(report.raw, f)
        return Path(name)
    path = Path(report)
    return path / "report.json" if path.is_dir() else path


def check(report: Report | str | os.PathLike[str], baseline: Report | str | os.PathLike[str],
          tolerance: float = 0.02) -> CheckResult:
    """The CI gate of ``report`` against ``baseline`` (each a Report, a report.json or a
    bench output folder), as data; the same rule as ``diabench check``."""
    done = _harness(["check", "--json", "--report", str(_report_file(report)), "--baseline",
                     str(_report_file(baseline)), "--tolerance", str(tolerance)],
                    progress=False, ok_codes=(0, 1))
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


def _compare_input(report: Report | str | os.PathLike[str]) -> Path:
    """A bench output folder where there is one (its runs/ give paired intervals), else
    the report file."""
    if isinstance(report, Report) and report.path is not None and report.path.name == "report.json":
        return report.path.parent
    return Path(report) if not isinstance(report, Report) else _report_file(report)


def compare(*reports: Report | str | os.PathLike[str], out: str | os.PathLike[str] | None = None
            ) -> CompareResult:
    """Reports side by side (``diabench compare``): the first is A, every other is
    compared with it. Each is a Report, a bench output folder (its runs pair with the
    other's by scene, for paired intervals) or a report.json file. ``out``: where
    compare.md/json/html go (a new temporary folder when None)."""
    if len(reports) < 2:
        raise ValueError("compare needs two reports or more")
    folder = _out_dir(out, "compare")
    paths = [str(_compare_input(r)) for r in reports]
    done = _harness(["compare", *paths, "--out", str(folder)], progress=False, ok_codes=(0, 1))
    file = folder / "compare.json"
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
