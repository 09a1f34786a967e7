"""docs/performance.md is generated (issue 11): it must equal ``benchmarks/report.py``'s
rendering of ``benchmarks/results.json``, so the page and the results never disagree."""

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _report():
    spec = importlib.util.spec_from_file_location("hexcpg_bench_report", ROOT / "benchmarks" / "report.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_performance_page_is_the_rendering_of_the_results():
    report = _report()
    results = json.loads((ROOT / "benchmarks" / "results.json").read_text())
    page = (ROOT / "docs" / "performance.md").read_text()
    assert page == report.render(results), "docs/performance.md is stale: run python benchmarks/report.py"
    # the comparison can fail: a result that changes changes the page
    results["single_step"]["network_step_median_us"] *= 2.0
    assert report.render(results) != page


def _run_module():
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    spec = importlib.util.spec_from_file_location("hexcpg_bench_run", ROOT / "benchmarks" / "run.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_section_has_its_own_provenance_on_the_page():
    report = _report()
    results = json.loads((ROOT / "benchmarks" / "results.json").read_text())
    assert "machine" not in results, "one machine block for every section: provenance is per section"
    sections = [k for k in results if k != "provenance"]
    missing = [k for k in sections if k not in results["provenance"]]
    assert not missing, f"sections without provenance: {missing}"
    for key in ("date", "commit", "libraries", "cores_allowed", "load_average_before", "load_average_after"):
        assert all(key in results["provenance"][k] for k in sections), key
    page = report.render(results)
    results["provenance"]["sim"]["date"] = "1999-01-01"  # a planted change shows on the page
    assert "| sim | 1999-01-01" in report.render(results) and "1999-01-01" not in page


def test_an_only_run_leaves_the_other_sections_provenance_alone():
    run = _run_module()
    res = {
        "machine": {"date": "old"},
        "a": {"x": 1},
        "b": {"x": 2},
        "provenance": {"a": {"date": "2000-01-01"}, "b": {"date": "2000-01-01"}},
    }
    run.measure(res, {"b": lambda quick: {"x": 3}}, False, {"b": ("numpy",)})
    assert res["a"] == {"x": 1} and res["provenance"]["a"] == {"date": "2000-01-01"}
    assert res["b"] == {"x": 3} and res["provenance"]["b"]["date"] != "2000-01-01"
    assert "numpy" in res["provenance"]["b"]["libraries"] and "machine" not in res
    assert res["provenance"]["b"]["cores_allowed"] >= 1


def _doc_figures():
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    spec = importlib.util.spec_from_file_location("hexcpg_bench_doc_figures", ROOT / "benchmarks" / "doc_figures.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# one figure each rendered doc quotes, planted changed: (doc, source, path into it)
PLANTED = {
    "docs/thesis-notes.md": ("scenarios", ["flat/tripod", "touch_accuracy", "joint1_direction"]),
    "src/hexcpg/data/thesis-notes.md": ("results", ["bus", "230400", "highest_sustained_hz"]),
    "docs/bus.md": ("results", ["bus_wire", "protocol2", "1000000_0ms", "rates_hz", "hexcpg", 2]),
    "docs/optimize.md": ("results", ["optimize", "scaling", "runs", "two", 2, "rollouts_per_s"]),
}


def test_every_doc_quotes_the_benchmark_figures_the_results_hold():
    # issue 26 item 4: a figure a benchmark produces is rendered from the results wherever a doc
    # quotes it (benchmarks/doc_figures.py); each doc must be its own rendering
    figs = _doc_figures()
    results, scenarios = figs.load()
    assert set(PLANTED) == set(figs.DOCS)
    for rel in figs.DOCS:
        text = (ROOT / rel).read_text(encoding="utf-8")
        assert figs.spans(text), f"{rel} renders no figure"
        assert figs.render_doc(text, results, scenarios) == text, f"{rel} is stale: python benchmarks/doc_figures.py"
        # the check can fail: one figure planted changed changes the doc
        import copy

        which, path = PLANTED[rel]
        planted = copy.deepcopy({"results": results, "scenarios": scenarios})
        node = planted[which]
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = node[path[-1]] * 0.5 + 1.0
        assert figs.render_doc(text, planted["results"], planted["scenarios"]) != text, rel
