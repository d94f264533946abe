"""diabench.api: predictors to --predictors entries (no harness needed), and generate / run
/ bench / check against the harness binary (DIABENCH_BIN, which tests/python_api.rs sets
to the binary under test; else the one `make build` links into .venv/bin)."""

from __future__ import annotations

import contextlib
import io
import os
import json
import shutil
import sys
import tempfile
import unittest
from pathlib import Path

import diabench
from diabench import api
from diabench.baselines import ConstantVelocity, NearestGap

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


def _user_module():
    """A user's top-level module file, `user_preds.py`, in a folder of its own, imported."""
    folder = Path(tempfile.mkdtemp())
    (folder / "user_preds.py").write_text(SCALED)
    sys.path.insert(0, str(folder))
    sys.modules.pop("user_preds", None)
    import user_preds

    sys.path.remove(str(folder))
    return user_preds, folder


class Entries(unittest.TestCase):
    """What each kind of predictor becomes, and what is refused before anything runs."""

    def setUp(self) -> None:
        self.out = Path(tempfile.mkdtemp())
        self.addCleanup(shutil.rmtree, self.out)
        module, folder = _user_module()
        self.addCleanup(shutil.rmtree, folder)
        self.Scaled = module.Scaled
        self.file = (folder / "user_preds.py").resolve()

    def entry(self, p):
        return api._entry(p, self.out)

    def test_names_and_strings_pass_through(self) -> None:
        self.assertEqual(self.entry("sgn"), ("sgn", None))
        self.assertEqual(self.entry("x=py:m.py:C"), ("x=py:m.py:C", None))

    def test_a_class_travels_by_its_module(self) -> None:
        entry, root = self.entry(ConstantVelocity)
        self.assertEqual(entry, "ConstantVelocity=py:diabench.baselines:ConstantVelocity")
        # diabench.baselines imports from the folder holding the diabench package; an
        # installed one (site-packages) is left to the harness's own venv.
        package = Path(diabench.__file__).resolve().parents[1]
        self.assertEqual(root, None if package.name == "site-packages" else package)

    def test_keyword_arguments_and_a_label_travel_as_a_json_file(self) -> None:
        entry, root = self.entry(diabench.predictor(self.Scaled, label="scaled2", scale=2.0))
        head, kwargs = entry.rsplit(":", 1)
        # A top-level module goes by its file: the harness hashes it into the cache key.
        self.assertEqual(head, f"scaled2=py:{self.file}:Scaled")
        self.assertIsNone(root)
        self.assertEqual(json.loads(Path(kwargs).read_text()), {"scale": 2.0})

    def test_an_instance_travels_pickled(self) -> None:
        entry, root = self.entry(self.Scaled(3.0))
        head, kwargs = entry.rsplit(":", 1)
        self.assertEqual(head, "Scaled=py:diabench.travel:Unpickled")
        self.assertEqual(root, self.file.parent)  # the pickle imports user_preds by name
        from diabench.travel import Unpickled

        carried = json.loads(Path(kwargs).read_text())
        self.assertEqual(len(carried["class_source"]), 64)  # the class file's digest
        back = Unpickled(**carried)
        self.assertIsInstance(back.inner, self.Scaled)
        self.assertEqual(back.inner.scale, 3.0)

    def test_what_cannot_travel_is_refused_naming_why(self) -> None:
        class Local:
            def predict(self, batch):  # pragma: no cover
                return None

        main_class = type("InMain", (), {"predict": lambda self, b: None, "__module__": "__main__"})
        unpicklable = self.Scaled()
        unpicklable.hook = lambda: 0  # a lambda does not pickle
        cases = [
            (Local, "inside"),
            (main_class, "__main__"),
            (lambda batch: None, "is a function"),
            (unpicklable, "does not pickle"),
            (object(), "no method predict"),
            (diabench.predictor(self.Scaled, label="bad label"), "must be letters"),
        ]
        for p, says in cases:
            with self.subTest(says=says):
                with self.assertRaises(diabench.PredictorError) as caught:
                    self.entry(p)
                self.assertIn(says, str(caught.exception))
        with self.assertRaises(diabench.PredictorError):
            diabench.predictor(self.Scaled, scale=object())  # not a JSON value
        with self.assertRaises(diabench.PredictorError):
            api._predictor_args([], self.out)

    def test_on_a_ray_cluster_only_what_ships_is_accepted(self) -> None:
        # A top-level module's class is shipped as its file.
        args, roots = api._predictor_args([self.Scaled, "cv"], self.out, remote=True)
        self.assertEqual(roots, [])
        self.assertIn(str(self.file), args[1])
        # An instance travels as a pickle in this machine's OUT.
        with self.assertRaises(diabench.PredictorError) as caught:
            api._predictor_args([self.Scaled()], self.out, remote=True)
        self.assertIn("other nodes", str(caught.exception))
        with self.assertRaises(diabench.PredictorError):
            diabench.bench(self.out / "no-suite.toml", predictors=[self.Scaled()],
                           out=self.out / "b", ray="auto")

    def test_run_refuses_before_any_scene(self) -> None:
        class Local:
            def predict(self, batch):  # pragma: no cover
                return None

        # The scene does not exist: the predictor is refused first, so that is the error.
        with self.assertRaises(diabench.PredictorError):
            diabench.run(self.out / "no-scene", predictors=[Local], out=self.out / "r")
        self.assertFalse((self.out / "r" / "events.jsonl").exists())


class WithTheHarness(unittest.TestCase):
    def setUp(self) -> None:
        self.tmp = Path(tempfile.mkdtemp())
        self.addCleanup(shutil.rmtree, self.tmp)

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
        other = json.loads(BASELINE.read_text())
        other["seed"] = 8
        path = self.tmp / "other.json"
        path.write_text(json.dumps(other))
        gate = diabench.check(BASELINE, path)
        self.assertFalse(gate.comparable)
        self.assertEqual(gate.differences[0]["what"], "seed")

    def test_compare_as_data(self) -> None:
        same = diabench.compare(BASELINE, diabench.load_report(BASELINE), out=self.tmp / "c")
        self.assertTrue(same.comparable)
        self.assertEqual(same.differences, [])
        self.assertGreater(same.tally["unchanged"], 1000)
        self.assertTrue({k for k, v in same.tally.items() if v} <= {"unchanged"})
        self.assertIn("# diabench compare", same.markdown)
        other = json.loads(BASELINE.read_text())
        other["seed"] = 8
        path = self.tmp / "other.json"
        path.write_text(json.dumps(other))
        apart = diabench.compare(BASELINE, path)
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
        with contextlib.redirect_stderr(io.StringIO()):
            result = diabench.run(
                scenes[0],
                predictors=["cv", diabench.predictor(ConstantVelocity, label="cv_class"),
                            ConstantVelocity()],
                end=60,
                out=self.tmp / "run",
            )
        self.assertEqual(result.predictors[:3], ["cv", "cv_class", "ConstantVelocity"])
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
