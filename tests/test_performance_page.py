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
