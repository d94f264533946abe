"""diabench.load_report / Report against a real report.json (the CI suite's baseline, which
`make ci-baseline` copies from a `bench` run) and hand-made broken ones.

Run by tests/python_api.rs with the repository's python/ first on sys.path.
"""

import contextlib
import importlib.util
import io
import json
import math
import os
import tempfile
import unittest
from pathlib import Path

import diabench
from diabench.report import ReportError, Value

ROOT = Path(__file__).resolve().parents[2]
BASELINE = ROOT / "scenarios" / "suites" / "ci.baseline.json"


class LoadReport(unittest.TestCase):
    def setUp(self) -> None:
        self.raw = json.loads(BASELINE.read_text())
        self.report = diabench.load_report(BASELINE)

    def test_rows_are_the_json_rows(self) -> None:
        self.assertEqual(len(self.report.rows), len(self.raw["results"]))
        for row, raw in zip(self.report.rows, self.raw["results"]):
            self.assertEqual(
                (row.predictor, row.family, row.regulation, row.horizon),
                (raw["predictor"], raw["family"], raw["regulation"], raw["horizon"]),
            )
            self.assertEqual(dict(row.counts), raw["counts"])
            for name, m in raw["metrics"].items():
                v = row.metrics[name]
                if m["value"] is None:
                    self.assertTrue(math.isnan(v.value))
                else:
                    self.assertEqual(v.value, m["value"])
                self.assertEqual(v.ci, None if m["ci"] is None else tuple(m["ci"]))

    def test_header(self) -> None:
        r = self.report
        self.assertEqual(
            (r.suite, r.seed, r.reference),
            (self.raw["suite"], self.raw["seed"], self.raw["reference"]),
        )
        self.assertFalse(r.stopped)
        self.assertEqual(
            r.predictors(), list(dict.fromkeys(x["predictor"] for x in self.raw["results"]))
        )
        self.assertIn("sgn", repr(r))

    def test_a_folder_reads_its_report_json(self) -> None:
        with tempfile.TemporaryDirectory() as d:
            (Path(d) / "report.json").write_text(BASELINE.read_text())
            self.assertEqual(len(diabench.load_report(d).rows), len(self.report.rows))

    def test_metric_and_row(self) -> None:
        raw = next(
            x
            for x in self.raw["results"]
            if (x["predictor"], x["family"], x["regulation"], x["horizon"])
            == ("sgn", "all", "all", "all")
        )
        v = self.report.metric("sgn", "accuracy")
        self.assertEqual(v.value, raw["metrics"]["accuracy"]["value"])
        with self.assertRaisesRegex(KeyError, "no row for predictor='nobody'.*predictors: sgn"):
            self.report.row("nobody")
        with self.assertRaisesRegex(KeyError, "has no metric 'accurracy'"):
            self.report.metric("sgn", "accurracy")

    def test_table_filters_and_flattens(self) -> None:
        rows = self.report.table(predictor="sgn", horizon="all")
        expected = [
            x for x in self.raw["results"] if x["predictor"] == "sgn" and x["horizon"] == "all"
        ]
        self.assertEqual(len(rows), len(expected))
        self.assertGreater(len(rows), 1)
        first, raw = rows[0], expected[0]
        self.assertEqual(first["frames"], raw["counts"]["frames"])
        ci = raw["metrics"]["accuracy"]["ci"]
        self.assertEqual(
            (first["accuracy_low"], first["accuracy_high"]),
            (None, None) if ci is None else tuple(ci),
        )
        several = self.report.table(predictor=["sgn", "cv"], intervals=False)
        self.assertEqual({r["predictor"] for r in several}, {"sgn", "cv"})
        self.assertFalse(any(k.endswith("_low") for k in several[0]))

    def test_comparisons_and_transfer(self) -> None:
        self.assertEqual(len(self.report.comparisons), len(self.raw["comparisons"]))
        c, raw = self.report.comparison_table()[0], self.raw["comparisons"][0]
        self.assertEqual(
            (c["a"], c["b"], c["difference"]), (raw["a"], raw["b"], raw["difference"]["value"])
        )
        self.assertEqual(len(self.report.transfer_table()), len(self.raw["transfer"]))

    def test_dataframes_or_a_clear_import_error(self) -> None:
        for method, module in (("to_pandas", "pandas"), ("to_polars", "polars")):
            if importlib.util.find_spec(module) is None:
                with self.assertRaisesRegex(ImportError, f"needs {module}"):
                    getattr(self.report, method)()
            else:
                frame = getattr(self.report, method)(horizon="all")
                self.assertEqual(len(frame), len(self.report.table(horizon="all")))


class ReadmeBlock(unittest.TestCase):
    def test_the_readme_block_runs(self) -> None:
        """README "A report in Python": its code block runs as written, from the repo root."""
        readme = (ROOT / "README.md").read_text()
        marker = "<!-- readme-python: report -->\n```python\n"
        self.assertIn(marker, readme)
        code = readme.split(marker, 1)[1].split("```", 1)[0]
        namespace: dict = {}
        cwd = os.getcwd()
        os.chdir(ROOT)
        try:
            with contextlib.redirect_stdout(io.StringIO()) as out:
                exec(compile(code, "README.md", "exec"), namespace)  # noqa: S102 (the README's own block)
        finally:
            os.chdir(cwd)
        printed = out.getvalue()
        self.assertIn("Report(suite='ci'", printed)
        self.assertIn("sgn's accuracy gain over the prior: +", printed)
        raw = json.loads(BASELINE.read_text())["results"]
        expected = []
        for r in raw:
            ci = r["metrics"]["skill_accuracy"]["ci"]
            cell = (r["predictor"], r["regulation"], r["horizon"])
            if cell == ("sgn", "all", "all") and ci is not None and (ci[0] > 0 or ci[1] < 0):
                expected.append(r["family"])
        self.assertEqual(namespace["beaten"], expected)
        self.assertTrue(expected)  # the CI suite's sgn beats the prior somewhere


class NotebookView(unittest.TestCase):
    def test_the_headline_as_html(self) -> None:
        report = diabench.load_report(BASELINE)
        page = report._repr_html_()
        self.assertIn("<table>", page)
        for p in report.predictors():
            self.assertIn(f"<th>{p}</th>", page)
        gain = report.metric("sgn", "skill_accuracy", family="t-intersection")
        self.assertIn(f"{gain.value:+.3f}", page)


class Value_(unittest.TestCase):
    def test_excludes_zero(self) -> None:
        self.assertTrue(Value(0.1, (0.01, 0.2)).excludes_zero())
        self.assertTrue(Value(-0.1, (-0.2, -0.01)).excludes_zero())
        self.assertFalse(Value(0.1, (-0.01, 0.2)).excludes_zero())
        self.assertFalse(Value(0.1, None).excludes_zero())


class BadInput(unittest.TestCase):
    def write(self, text: str) -> Path:
        d = tempfile.mkdtemp()
        p = Path(d) / "report.json"
        p.write_text(text)
        return p

    def test_missing_file_names_it(self) -> None:
        with self.assertRaisesRegex(ReportError, "nowhere/report.json: cannot read"):
            diabench.load_report("/nowhere/report.json")

    def test_bad_json_names_file_and_position(self) -> None:
        p = self.write('{"suite": "ci",\n  oops}')
        with self.assertRaisesRegex(
            ReportError, f"{p}: not a report \\(bad JSON at line 2, column 3"
        ):
            diabench.load_report(p)

    def test_not_a_report(self) -> None:
        with self.assertRaisesRegex(ReportError, "no `results`"):
            diabench.load_report(self.write('{"suite": "ci", "seed": 1}'))
        with self.assertRaisesRegex(ReportError, "`seed` should be int"):
            diabench.load_report(self.write('{"suite": "ci", "seed": "7", "results": []}'))
        with self.assertRaisesRegex(ReportError, "not an object"):
            diabench.load_report(self.write("[1, 2]"))

    def test_a_bad_metric_names_its_row(self) -> None:
        raw = {
            "suite": "ci",
            "seed": 1,
            "results": [
                {
                    "predictor": "sgn",
                    "family": "all",
                    "regulation": "all",
                    "horizon": "all",
                    "counts": {},
                    "metrics": {"accuracy": 0.5},
                }
            ],
        }
        with self.assertRaisesRegex(
            ReportError, r"results\[0\]: metrics.accuracy: a metric should be"
        ):
            diabench.load_report(self.write(json.dumps(raw)))


if __name__ == "__main__":
    unittest.main()
