"""diabench.api: predictors to --predictors entries (no harness needed), and generate / run
/ bench / check against the harness binary (DIABENCH_BIN, which tests/python_api.rs sets
to the binary under test; else the one `make build` links into .venv/bin)."""

from __future__ import annotations

import contextlib
import io
import os
import json
import shutil
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

import diabench
from diabench import api
from diabench.baselines import ConstantVelocity

ROOT = Path(__file__).resolve().parents[2]
BASELINE = ROOT / "scenarios" / "suites" / "ci.baseline.json"


SCALED = """
from diabench.baselines import NearestGap


class Scaled:
    def __init__(self, scale=1.0):
        self.scale = scale

    def predict(self, batch):
        return NearestGap().predict(batch)
"""


#: tests/search.rs's space: two regulations and one demand range of a T-intersection,
#: two-minute scenes, four points (two batches of two) of cv's error rate.
SEARCH_SPACE = (ROOT / "tests" / "small-search.toml").read_text()


class UserCode:
    """A user's code outside any installed package, imported as a user would: a top-level
    module file `user_preds.py` and a package `userpkg/models.py`, each in a folder of
    its own that is on sys.path only while importing (the harness's workers get it
    through PYTHONPATH)."""

    def __init__(self) -> None:
        self.folder = Path(tempfile.mkdtemp())
        (self.folder / "user_preds.py").write_text(SCALED)
        (self.folder / "userpkg").mkdir()
        (self.folder / "userpkg" / "__init__.py").write_text("")
        (self.folder / "userpkg" / "models.py").write_text(SCALED)
        sys.path.insert(0, str(self.folder))
        for name in ("user_preds", "userpkg", "userpkg.models"):
            sys.modules.pop(name, None)
        import user_preds
        import userpkg.models

        sys.path.remove(str(self.folder))
        self.Scaled = user_preds.Scaled
        self.PackageScaled = userpkg.models.Scaled
        self.file = (self.folder / "user_preds.py").resolve()

    def remove(self) -> None:
        shutil.rmtree(self.folder)


class Entries(unittest.TestCase):
    """What each kind of predictor becomes, and what is refused before anything runs."""

    def setUp(self) -> None:
        self.out = Path(tempfile.mkdtemp())
        self.addCleanup(shutil.rmtree, self.out)
        self.user = UserCode()
        self.addCleanup(self.user.remove)

    def entry(self, p):
        e = api._entry(p, self.out)
        return e.text, e.root

    def carried(self, text: str) -> dict:
        return json.loads(Path(text.rsplit(":", 1)[1]).read_text())

    def test_names_and_strings_pass_through(self) -> None:
        self.assertEqual(self.entry("sgn"), ("sgn", None))
        self.assertEqual(self.entry("x=py:m.py:C"), ("x=py:m.py:C", None))
        # Strings are named as the harness names them: two py: classes are two names,
        # and a class object named like a py: string's class is one name twice.
        args, _ = api._predictor_args(["py:a.py:A", "py:b.py:B", "sgn:/m"], self.out)
        self.assertEqual(args[1], "py:a.py:A,py:b.py:B,sgn:/m")
        with self.assertRaises(diabench.PredictorError):
            api._predictor_args([f"py:{self.user.file}:Scaled", self.user.Scaled], self.out)

    def test_a_top_level_modules_class_goes_by_its_file(self) -> None:
        # The harness hashes the file into the cache key and ships it to Ray nodes.
        text, root = self.entry(diabench.predictor(self.user.Scaled, label="scaled2", scale=2.0))
        head = text.rsplit(":", 1)[0]
        self.assertEqual(head, f"scaled2=py:{self.user.file}:Scaled")
        self.assertIsNone(root)
        self.assertEqual(self.carried(text), {"scale": 2.0})
        self.assertEqual(self.entry(self.user.Scaled), (f"Scaled=py:{self.user.file}:Scaled", None))

    def test_a_source_tree_packages_class_carries_the_packages_digest(self) -> None:
        text, root = self.entry(diabench.predictor(self.user.PackageScaled, label="pkg", scale=4))
        self.assertTrue(text.startswith("pkg=py:diabench.travel:Imported:"), text)
        self.assertEqual(root, self.user.folder.resolve())
        carried = self.carried(text)
        self.assertEqual(
            {k: carried[k] for k in ("module", "name", "kwargs")},
            {"module": "userpkg.models", "name": "Scaled", "kwargs": {"scale": 4}},
        )
        # An edit anywhere in the package changes the digest, so the cache key.
        (self.user.folder / "userpkg" / "__init__.py").write_text("# edited\n")
        again = self.carried(self.entry(diabench.predictor(self.user.PackageScaled, label="pkg", scale=4))[0])
        self.assertNotEqual(again["source"], carried["source"])
        from diabench.travel import Imported

        sys.path.insert(0, str(self.user.folder))
        try:
            made = Imported(**carried)
        finally:
            sys.path.remove(str(self.user.folder))
        self.assertEqual(made.inner.scale, 4)

    def test_an_installed_packages_class_goes_by_module_name(self) -> None:
        package = Path(diabench.__file__).resolve().parents[1]
        text, root = self.entry(ConstantVelocity)
        if package.name == "site-packages":
            self.assertEqual(text, "ConstantVelocity=py:diabench.baselines:ConstantVelocity")
            self.assertIsNone(root)
        else:  # this tree's python/ (PYTHONPATH), a source tree like any other
            self.assertTrue(text.startswith("ConstantVelocity=py:diabench.travel:Imported:"))
            self.assertEqual(root, package)

    def test_an_instance_travels_pickled_under_a_label_of_its_own(self) -> None:
        text, root = self.entry(diabench.predictor(self.user.Scaled(3.0), label="three"))
        self.assertTrue(text.startswith("three=py:diabench.travel:Unpickled:"), text)
        self.assertEqual(root, self.user.folder.resolve())  # the pickle imports user_preds
        carried = self.carried(text)
        self.assertEqual(len(carried["class_source"]), 64)  # the class file's digest
        from diabench.travel import Unpickled

        back = Unpickled(**carried)
        self.assertIsInstance(back.inner, self.user.Scaled)
        self.assertEqual(back.inner.scale, 3.0)
        # One instance alone is a list of one.
        args, _ = api._predictor_args(self.user.Scaled(), self.out)
        self.assertTrue(args[1].startswith("Scaled=py:diabench.travel:Unpickled:"))

    def test_what_cannot_travel_is_refused_naming_why(self) -> None:
        class Local:
            def predict(self, batch):  # pragma: no cover
                return None

        main_class = type("InMain", (), {"predict": lambda self, b: None, "__module__": "__main__"})
        unpicklable = self.user.Scaled()
        unpicklable.hook = lambda: 0  # a lambda does not pickle
        cases = [
            (Local, "inside"),
            (main_class, "__main__"),
            (lambda batch: None, "is a function"),
            (unpicklable, "does not pickle"),
            (object(), "no method predict"),
        ]
        for p, says in cases:
            with self.subTest(says=says):
                with self.assertRaises(diabench.PredictorError) as caught:
                    self.entry(p)
                self.assertIn(says, str(caught.exception))
        for make, says in [
            (lambda: diabench.predictor(self.user.Scaled, label="bad label"), "must be letters"),
            (lambda: diabench.predictor(self.user.Scaled, label="x\n"), "must be letters"),
            (lambda: diabench.predictor(self.user.Scaled, scale=object()), "not JSON values"),
            (lambda: diabench.predictor(self.user.Scaled, scale=float("nan")), "not JSON values"),
            (lambda: diabench.predictor(self.user.Scaled(), scale=1), "keyword arguments are for a class"),
            (lambda: api._predictor_args([], self.out), "empty"),
            (lambda: api._predictor_args([self.user.Scaled(), self.user.Scaled()], self.out), "listed twice"),
        ]:
            with self.subTest(says=says):
                with self.assertRaises(diabench.PredictorError) as caught:
                    make()
                self.assertIn(says, str(caught.exception))

    def test_a_path_with_a_colon_or_comma_is_refused(self) -> None:
        for odd in ("a:b", "a,b"):
            with self.subTest(odd=odd), self.assertRaises(diabench.PredictorError):
                api._predictor_args([diabench.predictor(self.user.Scaled, scale=1)], self.out / odd)

    def test_on_a_ray_cluster_only_what_ships_is_accepted(self) -> None:
        args, roots = api._predictor_args([self.user.Scaled, "cv"], self.out, remote=True)
        self.assertEqual(roots, [])
        self.assertIn(str(self.user.file), args[1])
        for p in (self.user.Scaled(), ConstantVelocity(), self.user.PackageScaled):
            with self.subTest(p=p), self.assertRaises(diabench.PredictorError) as caught:
                api._predictor_args([p], self.out, remote=True)
            self.assertIn("other nodes", str(caught.exception))

    def test_bench_passes_its_settings_as_the_clis_flags_and_reads_a_fresh_report(self) -> None:
        seen = []

        def harness(args, **kwargs):
            seen.append(list(args))
            if "--resume" not in args:  # the second call writes no report
                shutil.copy(BASELINE, self.out / "b" / "report.json")
            return subprocess.CompletedProcess(args, 0, "", "")

        real, api._harness = api._harness, harness
        try:
            report = diabench.bench("s.toml", ["cv"], out=self.out / "b", jobs=2, end=60,
                                    predict_timeout=5, task_timeout=100, cache=False)
            self.assertEqual(report.suite, "ci")
            self.assertEqual(seen[0], ["bench", "--suite", "s.toml", "--out", str(self.out / "b"),
                                       "--predictors", "cv", "--jobs", "2", "--end", "60",
                                       "--predict-timeout", "5", "--task-timeout", "100",
                                       "--no-cache"])
            os.utime(self.out / "b" / "report.json", (0, 0))  # an earlier run's report
            with self.assertRaises(diabench.HarnessError) as caught:
                diabench.bench("s.toml", out=self.out / "b", resume=True)
            self.assertIn("wrote no report", caught.exception.message)
        finally:
            api._harness = real

    def test_nothing_runs_when_a_predictor_or_an_argument_is_refused(self) -> None:
        class Local:
            def predict(self, batch):  # pragma: no cover
                return None

        def harness(*args, **kwargs):  # pragma: no cover - must not be reached
            raise AssertionError(f"the harness ran: {args}")

        real, api._harness = api._harness, harness
        try:
            with self.assertRaises(diabench.PredictorError):
                diabench.run(self.out / "scene", predictors=[Local], out=self.out / "r")
            with self.assertRaises(diabench.PredictorError):
                diabench.bench(self.out / "suite.toml", predictors=[self.user.Scaled()],
                               out=self.out / "b", ray="auto")
            with self.assertRaises(ValueError):
                diabench.run(self.out / "scene", predictors=["cv"], seed=3)
        finally:
            api._harness = real


class WithTheHarness(unittest.TestCase):
    def setUp(self) -> None:
        self.tmp = Path(tempfile.mkdtemp())
        self.addCleanup(shutil.rmtree, self.tmp)

    def another_seed(self) -> Path:
        """The CI baseline as if made with another seed: not comparable with it."""
        other = json.loads(BASELINE.read_text())
        other["seed"] = 8
        path = self.tmp / "other.json"
        path.write_text(json.dumps(other))
        return path

    def test_check_against_itself_and_a_better_baseline(self) -> None:
        same = diabench.check(BASELINE, BASELINE)
        self.assertTrue(same.ok and same.comparable)
        self.assertGreater(same.compared, 100)
        self.assertEqual(same.regressions, [])
        better = json.loads(BASELINE.read_text())
        for row in better["results"]:
            v = row["metrics"]["accuracy"]["value"]
            if v is not None:
                row["metrics"]["accuracy"]["value"] = v + 0.1
        path = self.tmp / "better.json"
        path.write_text(json.dumps(better))
        gate = diabench.check(diabench.load_report(BASELINE), path)
        self.assertFalse(gate)
        self.assertTrue(gate.regressions)
        self.assertTrue(all("accuracy" in r.text for r in gate.regressions))
        excess = [r.excess for r in gate.regressions if r.excess is not None]
        self.assertEqual(excess, sorted(excess, reverse=True))
        gate = diabench.check(BASELINE, self.another_seed())
        self.assertFalse(gate.comparable)
        self.assertEqual(gate.differences[0]["what"], "seed")

    def test_compare_as_data(self) -> None:
        same = diabench.compare(BASELINE, diabench.load_report(BASELINE), out=self.tmp / "c")
        self.assertTrue(same.comparable)
        self.assertEqual(same.differences, [])
        self.assertGreater(same.tally["unchanged"], 1000)
        self.assertTrue({k for k, v in same.tally.items() if v} <= {"unchanged"})
        self.assertIn("# diabench compare", same.markdown)
        apart = diabench.compare(BASELINE, self.another_seed())
        self.assertFalse(apart.comparable)
        self.assertTrue(any("seed" in d for d in apart.not_comparable), apart.not_comparable)
        with self.assertRaises(diabench.HarnessError):
            diabench.compare(BASELINE, self.tmp / "missing.json")
        with self.assertRaises(ValueError):
            diabench.compare(BASELINE)

    def test_an_unreadable_report_is_a_harness_error(self) -> None:
        with self.assertRaises(diabench.HarnessError) as caught:
            diabench.check(self.tmp / "missing.json", BASELINE)
        self.assertEqual(caught.exception.returncode, 1)
        self.assertIn("missing.json", caught.exception.message)

    def test_generate_then_run_with_objects_gives_the_built_in_scores(self) -> None:
        quiet = io.StringIO()
        with contextlib.redirect_stderr(quiet):
            scenes = diabench.generate("t-intersection", regulation="stop", seed=3,
                                       out=self.tmp / "scenes", progress=False)
        self.assertEqual(len(scenes), 1)
        self.assertTrue(any(scenes[0].glob("*.sumocfg")), scenes[0])
        self.assertEqual(quiet.getvalue(), "", "progress=False prints nothing")
        user = UserCode()
        self.addCleanup(user.remove)
        with contextlib.redirect_stderr(io.StringIO()):
            result = diabench.run(
                scenes[0],
                predictors=["cv", diabench.predictor(ConstantVelocity, label="cv_class"),
                            ConstantVelocity(), "nearest",
                            # the user's own code, imported in the workers from its folder
                            diabench.predictor(user.Scaled(2.0), label="near_instance"),
                            diabench.predictor(user.PackageScaled, label="near_pkg", scale=5)],
                end=60,
                out=self.tmp / "run",
            )
        self.assertEqual(result.predictors[:6], ["cv", "cv_class", "ConstantVelocity", "nearest",
                                                 "near_instance", "near_pkg"])
        for label in ("near_instance", "near_pkg"):  # Scaled answers as NearestGap does
            self.assertEqual({k: _same(v) for k, v in result.scores(label).items()},
                             {k: _same(v) for k, v in result.scores("nearest").items()})
        self.assertTrue(result.events, "a 60 s stop T-intersection has insertion events")
        built_in = result.scores("cv")
        # The numpy cv is the Rust cv exactly (tests/py_predictor.rs), so every score is
        # the same whichever way the class travelled.
        self.assertGreater(result.run["frames"], 0)
        for label in ("cv_class", "ConstantVelocity"):
            self.assertEqual({k: _same(v) for k, v in result.scores(label).items()},
                             {k: _same(v) for k, v in built_in.items()})
        with self.assertRaises(KeyError):
            result.scores("sgn")

    def test_a_search_with_a_python_class_finds_what_the_built_in_finds_and_replays(self) -> None:
        """diabench.search with the numpy ConstantVelocity as its target evaluates the same
        points with the same objectives as the CLI's search of the built-in cv (the two
        are the same predictor exactly), and replaying its worst point through the
        recorded `py:` entry gives the recorded objective."""
        space = self.tmp / "space.toml"
        space.write_text(SEARCH_SPACE)
        quiet = io.StringIO()
        with contextlib.redirect_stderr(quiet):
            found = diabench.search(space, diabench.predictor(ConstantVelocity, label="cv_py"),
                                    out=self.tmp / "s", seed=3, jobs=2, progress=False)
            builtin = diabench.search(space, "cv", out=self.tmp / "b", seed=3, jobs=2,
                                      progress=False)
        self.assertEqual(quiet.getvalue(), "")
        self.assertEqual((found.target, found.objective, found.threshold),
                         ("cv_py", "error-rate", 0.5))
        self.assertEqual(len(found.points), 4)
        self.assertEqual([(p.values, p.objective) for p in found.points],
                         [(p.values, p.objective) for p in builtin.points])
        self.assertTrue(all(p.objective is not None and 0.0 <= p.objective <= 1.0
                            for p in found.points), found.table())
        failing = [p.index for p in found.failures]
        self.assertEqual(failing, found.record["failures"])
        objectives = [p.objective for p in found.failures]
        self.assertEqual(objectives, sorted(objectives, reverse=True), "worst first")
        rows = found.table()
        self.assertEqual(set(rows[0]) - {"index", "batch", "objective", "low", "high", "failure"},
                         {"regulation", "demand.major_rate"})
        worst = max(found.points, key=lambda p: p.objective or -1.0)
        with contextlib.redirect_stderr(io.StringIO()):
            self.assertEqual(found.replay(worst.index, progress=False), worst.objective)

    def test_a_failing_run_raises_with_the_harness_message(self) -> None:
        with self.assertRaises(diabench.HarnessError) as caught:
            diabench.run(self.tmp / "no-scene", predictors=["cv"], out=self.tmp / "r",
                         progress=False)
        self.assertEqual(caught.exception.returncode, 1)
        self.assertIn("no-scene", caught.exception.message)


class ReadmeBlocks(unittest.TestCase):
    def test_the_from_python_blocks_run_and_give_the_clis_rows(self) -> None:
        """README "From Python": the predictor file and the driver run as written (from
        the repo root); every row the CLI's baseline has comes back with its numbers."""
        readme = (ROOT / "README.md").read_text()
        blocks = {}
        for name in ("predictor", "driver"):
            marker = f"<!-- readme-python: api {name} -->\n```python\n"
            self.assertIn(marker, readme)
            blocks[name] = readme.split(marker, 1)[1].split("```", 1)[0]
        tmp = Path(tempfile.mkdtemp())
        self.addCleanup(shutil.rmtree, tmp)
        (tmp / "my_predictor.py").write_text(blocks["predictor"])
        sys.path.insert(0, str(tmp))
        self.addCleanup(sys.path.remove, str(tmp))
        shutil.rmtree(ROOT / "results" / "ci-python", ignore_errors=True)
        namespace: dict = {}
        cwd = os.getcwd()
        os.chdir(ROOT)
        try:
            with contextlib.redirect_stdout(io.StringIO()) as out:
                exec(compile(blocks["driver"], "README.md", "exec"), namespace)  # noqa: S102
        finally:
            os.chdir(cwd)
        printed = out.getvalue()
        self.assertIn("gate: ok", printed)
        self.assertRegex(printed, r"soft  accuracy 0\.\d+")
        report = namespace["report"]
        baseline = diabench.load_report(BASELINE)
        got = {(r.predictor, r.family, r.regulation, r.horizon): r for r in report.rows}
        for want in baseline.rows:
            with self.subTest(row=(want.predictor, want.family, want.regulation, want.horizon)):
                row = got[(want.predictor, want.family, want.regulation, want.horizon)]
                for name, value in want.metrics.items():
                    self.assertEqual(_same(row.metrics[name].value), _same(value.value), name)


def _same(x: float) -> object:
    # NaN (a metric with no value) equals NaN here.
    return "nan" if x != x else x


if __name__ == "__main__":
    sys.exit(unittest.main())
