"""`hexcpg reproduce --quick`: the claim table first, one honest verdict per claim, provenance,
every section and figure, and note links that land on the note."""

import contextlib
import html
import io
import json
import os
import re
from pathlib import Path

import pytest

from hexcpg.cli import main
from hexcpg.experiments.reproduce import (
    NOTES_HTML,
    SECTIONS,
    VERDICT_TEXT,
    VERDICTS,
    note_ids,
    notes_markdown,
    render_notes,
    verdict_of,
)

REPO_NOTES = Path(__file__).resolve().parents[1] / "docs" / "thesis-notes.md"

# The verdicts of the key rows, pinned (issue 11): what the printed setting gives decides.
EXPECTED = {
    # Ch. 3.2's trends hold for Table 5.1's oscillator as printed
    "3.2.1: u0 has no relation with the period": "reproduced",
    "3.2.2: larger beta: the period becomes smaller": "reproduced",
    # the printed wave and quadruped matrices do not give their gaits (G2, G4); the printed tripod
    # groups its legs as the sentence says, after its transient (G6)
    "eq. 5.1 gives the wave gait": "contradicted",
    "eq. 5.2 gives the quadruped gait": "contradicted",
    "eq. 5.3 gives the tripod gait": "reproduced",
    # the 2 s cycle comes from hexcpg's time scales (C2)
    "one tripod cycle lasts 2 s (Fig. 5.4)": "redesign",
    # the "y > 0" rule fails both: the wave's 0.54, the quadruped's 0.688-0.696 is 2-3 ticks of its
    # 83-tick cycle off 0.667, past a duty factor's one-tick resolution (M1)
    "the wave gait has duty factor 0.833 (5.1)": "redesign",
    "the quadruped gait has duty factor 0.667 (5.1)": "redesign",
    "the tripod gait has duty factor 0.500 (5.1)": "redesign",
    # transitions: the printed matrices cannot; weights alone fail tripod -> wave (G7)
    "a gait transition by changing the weights, for each of tripod -> wave, wave -> quadruped, "
    "quadruped -> tripod": "redesign",
    # eq. 4.15 meets Fig. 5.8's bounds only with the sample time and gains hexcpg chose (the thesis
    # prints none, T3); Fig. 5.10's joint travel is not met even so
    "the error converges within 0.3 s (Fig. 5.8)": "redesign",
    "retract error within +-0.5 mm (Fig. 5.8)": "redesign",
    "joint 3 stays at 0 (Fig. 5.10)": "redesign",
    "in the cycle, joint 1 up by 0.25 rad (Fig. 5.10)": "contradicted",
    "Table 5.4: theta = [0, -pi/2, 0, 0] puts the foot at [0.129, 0, -0.188] m": "contradicted",
    # the thesis's own detector, scored as the printed setting (P3)
    "the direction of the joint-1 load detects touch (2.2.2)": "reproduced",
    "the real robot walks up the slope (Ch. 5's experiment)": "untestable",
}
# The verdict counts of the whole table (issue 26): 30 claims, each quoting its sentence.
COUNTS = {"reproduced": 11, "contradicted": 6, "redesign": 12, "untestable": 1}
# Checks that test no sentence of the thesis: not claims, not counted (issue 26 item 1).
BEYOND = (
    "a wave gait with a 2 s cycle",
    "a quadruped gait with a 2 s cycle",
    "the tripod gait is statically stable",
    "the AX-12A's 1.5 N m carries the walk (Table 2.1)",
    "walking over rough terrain (2 cm bumps)",
)
THESIS_TEXT = Path(os.environ.get("HEXCPG_THESIS_TEXT", "/work/shared/seed/000_830cd73e35ab0b54.txt"))


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    buf = io.StringIO()
    # the figures at half the resolution and uncropped (each PNG is still every figure's, drawn
    # once, not twice): what these tests read is which figures exist and the report's text
    with contextlib.redirect_stdout(buf), pytest.MonkeyPatch.context() as mp:
        mp.setattr("hexcpg.plotting.SAVE_DPI", 60)
        mp.setattr("hexcpg.plotting.SAVE_BBOX", None)
        assert main(["reproduce", "--out", str(out), "--quick", "--json"]) == 0
    return out, (out / "index.html").read_text(), json.loads(buf.getvalue())


def _claim_rows(doc):
    table = doc[doc.index('id="claim-table"') : doc.index("</table>", doc.index('id="claim-table"'))]
    rows = re.findall(r"<tr(?: class=\"([^\"]*)\")?>(.*?)</tr>", table)[1:]
    out = []
    for cls, row in rows:
        cells = [html.unescape(re.sub("<.*?>", "", c)).strip() for c in re.findall(r"<td[^>]*>(.*?)</td>", row)]
        out.append((cls, cells, row))
    return out


def test_every_section_and_figure_is_present(report):
    out, doc, _ = report
    for key in SECTIONS:
        assert f'id="{key}"' in doc, key
    images = re.findall(r'<img src="([^"]+)"', doc)
    assert len(images) >= 20
    for name in images:
        path = out / name
        assert path.exists() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    for fig in ("3.2", "3.6", "5.1", "5.3", "5.4", "5.8"):
        assert f"Fig. {fig}" in doc or f"Figs. {fig}" in doc


def test_the_slope_still_has_no_black_void(report):
    # Issue 13: the still's top was a black sky. Near-black pixels (sum of RGB < 30 of 765)
    # now cover < 1 % of the frame (the old camera left ~20 %).
    import imageio.v3 as iio
    import numpy as np

    out, doc, _ = report
    if "slope_still.png" not in doc:
        pytest.skip("no offscreen GL here")
    img = iio.imread(out / "slope_still.png")[..., :3].astype(int)
    assert np.mean(img.sum(axis=2) < 30) < 0.01


def test_claim_table_comes_first_with_counted_coloured_verdicts(report):
    _, doc, summary = report
    assert doc.index('id="claim-table"') < doc.index("<img")
    assert doc.index('id="verdict-counts"') < doc.index('id="claim-table"')
    rows = _claim_rows(doc)
    assert len(rows) == summary["n_claims"]
    verdicts = [summary_row["verdict"] for summary_row in summary["claims"]]
    for (cls, cells, _), v in zip(rows, verdicts):
        assert len(cells) == 8 and all(cells[:5]) and cells[7], cells
        assert cls == f"v-{v}" and cells[6] == VERDICT_TEXT[v]  # coloured by class, in words
        assert "True" not in cells and "False" not in cells
        if v == "redesign" or cells[4].startswith("not testable as printed"):
            assert cells[5], cells  # the row says how hexcpg meets it, or what it measured
    # the counts at the top and in --json are the rows' verdicts
    counts = summary["counts"]
    assert set(counts) == set(VERDICTS) and sum(counts.values()) == summary["n_claims"]
    for v in VERDICTS:
        assert counts[v] == verdicts.count(v)
        assert f"{counts[v]} {html.escape(VERDICT_TEXT[v])}</span>" in doc
    assert counts == COUNTS
    # the contradictions are listed at the top, before the table
    top = doc[doc.index('id="disagreements"') : doc.index('id="claim-table"')]
    assert len(re.findall(r"<li>", top)) == counts["contradicted"]
    for c in summary["claims"]:
        if c["verdict"] == "contradicted":
            assert html.escape(c["claim"]) in top


def test_every_claim_quotes_its_thesis_sentence(report):
    from hexcpg.experiments.thesis_sources import SOURCES, unsourced

    _, doc, summary = report
    text = THESIS_TEXT.read_text(encoding="utf-8") if THESIS_TEXT.exists() else None
    assert unsourced(summary["claims"], text) == []
    if text is not None:  # every quote the package keeps is the thesis's, word for word
        assert unsourced([{"claim": k, "source": v.where, "quote": v.quote} for k, v in SOURCES.items()], text) == []
    for c in summary["claims"]:
        assert f"<q>{html.escape(c['quote'])}</q>" in doc
    # the check can fail: a row with no source, no quote, or a quote the thesis never printed
    planted = dict(summary["claims"][0])
    assert unsourced([{**planted, "source": ""}]) == [f"{planted['claim']}: no thesis source"]
    assert unsourced([{**planted, "quote": ""}]) == [f"{planted['claim']}: no thesis source"]
    if text is not None:
        made_up = {**planted, "quote": "The robot walks over rough terrain at 1 m/s."}
        assert unsourced([made_up], text) == [f"{planted['claim']}: the quote is not in the thesis"]


def test_checks_beyond_the_thesis_are_listed_apart_and_not_counted(report):
    _, doc, summary = report
    beyond = [b["check"] for b in summary["beyond_the_thesis"]]
    claims = [c["claim"] for c in summary["claims"]]
    for check in BEYOND:
        assert check in beyond and check not in claims, check
    table = doc[doc.index('id="beyond-table"') : doc.index("</table>", doc.index('id="beyond-table"'))]
    assert "verdict" not in table and all(html.escape(b) in table for b in beyond)
    assert doc.index('id="verdict-counts"') < doc.index('id="claim-table"') < doc.index('id="beyond-table"')


def test_not_testable_as_printed_rows_carry_the_redesigns_result(report):
    _, _, summary = report
    rows = {c["claim"]: c for c in summary["claims"]}
    travel = rows["in the cycle, joint 1 up by 0.25 rad (Fig. 5.10)"]
    assert travel["printed"].startswith("not testable as printed") and "theta2 sign-corrected" in travel["hexcpg"]
    touch = rows["the direction of the joint-1 load detects touch (2.2.2)"]
    assert "the thesis's detector" in touch["printed"] and touch["hexcpg"] == ""


def test_key_rows_have_their_pinned_verdicts(report):
    _, _, summary = report
    got = {c["claim"]: c["verdict"] for c in summary["claims"]}
    for claim, verdict in EXPECTED.items():
        assert got.get(claim) == verdict, (claim, got.get(claim), verdict)


def test_provenance_is_recorded(report):
    _, doc, summary = report
    prov = summary["provenance"]
    for key in ("hexcpg", "commit", "date", "mode", "python", "libraries", "machine"):
        assert prov[key], key
        assert f"<th>{key}</th><td>{html.escape(prov[key])}</td>" in doc
    assert prov["mode"].startswith("--quick") and summary["quick"] is True
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC", prov["date"])
    assert "numpy" in prov["libraries"] and "mujoco" in prov["libraries"]


def test_every_note_link_lands_on_an_element_with_that_id(report):
    out, doc, _ = report
    notes = (out / NOTES_HTML).read_text()
    ids = set(re.findall(r'id="([^"]+)"', notes))
    links = re.findall(rf'href="{re.escape(NOTES_HTML)}#([^"]+)"', doc)
    assert len(links) >= 40
    for target in links:
        assert target in ids, target


def test_render_notes_anchors_every_row_id():
    md = "| # | a |\n|---|---|\n| Q1 | text |\n\n- Q2: listed\n- Q3: also\n"
    page = render_notes(md)
    for rid in ("Q1", "Q2", "Q3"):
        assert f'id="{rid}"' in page
    assert note_ids(md) == ["Q1", "Q2", "Q3"]


def test_packaged_notes_are_the_docs_notes():
    # One source of truth: docs/thesis-notes.md; the package ships a copy for installed wheels.
    # If this fails: cp docs/thesis-notes.md src/hexcpg/data/thesis-notes.md
    if not REPO_NOTES.exists():
        pytest.skip("not a source checkout")
    assert notes_markdown() == REPO_NOTES.read_text(encoding="utf-8")
    assert len(note_ids(notes_markdown())) >= 50


def test_verdict_rule():
    assert verdict_of(True, None) == verdict_of(True, True) == verdict_of(True, False) == "reproduced"
    assert verdict_of(False, True) == verdict_of(None, True) == "redesign"
    assert verdict_of(False, False) == verdict_of(False, None) == verdict_of(None, False) == "contradicted"


@pytest.mark.no_cover  # its lines are traced by other tests: tests/README.md
def test_the_progress_bar_moves_inside_the_first_step(tmp_path, monkeypatch):
    """Issue 13: progress from the first second, not ``0/9 [?]`` until the first step ends."""
    import tqdm

    from hexcpg.experiments import reproduce

    first = reproduce.REPRODUCE_STEPS[0]
    monkeypatch.setattr(reproduce, "REPRODUCE_STEPS", (first, (lambda rep: None, 1.0, 0)))
    shown: list[float] = []
    refresh = tqdm.tqdm.refresh

    def record(self, *args, **kwargs):
        shown.append(float(self.n))
        return refresh(self, *args, **kwargs)

    monkeypatch.setattr(tqdm.tqdm, "refresh", record)
    reproduce.run_reproduce(tmp_path / "r", quick=True, progress=True)
    total = first[1] + 1.0
    inside = [n for n in shown if 0.0 < n < first[1]]  # shown while the first step ran
    assert len(inside) >= first[2] - 1 >= 2, shown  # a figure at a time
    assert inside == sorted(inside) and shown[-1] == total


def test_reproduce_summary_counts_each_verdict_and_names_the_folder():
    from hexcpg.experiments.reproduce import reproduce_summary

    out = {"n_claims": 3, "counts": {"reproduced": 2, "refuted": 1}, "figures": ["a.png"], "elapsed_s": 61.6}
    assert reproduce_summary(out, "rep") == (
        "wrote rep/index.html and thesis-notes.html: 3 claims (2 reproduced, 1 refuted), 1 figures, 62 s"
    )
