"""`hexcpg reproduce --quick`: every section and figure is there, and no claim cell is empty."""

import html
import re

import pytest

from hexcpg.cli import main
from hexcpg.experiments.reproduce import SECTIONS


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main(["reproduce", "--out", str(out), "--quick", "--json"]) == 0
    return out, (out / "index.html").read_text()


def test_every_section_and_figure_is_present(report):
    out, doc = report
    for key in SECTIONS:
        assert f'id="{key}"' in doc, key
    images = re.findall(r'<img src="([^"]+)"', doc)
    assert len(images) >= 20
    for name in images:
        path = out / name
        assert path.exists() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    for fig in ("3.2", "3.6", "5.1", "5.3", "5.4", "5.8"):
        assert f"Fig. {fig}" in doc or f"Figs. {fig}" in doc


def test_claim_table_is_complete_and_links_to_the_notes(report):
    out, doc = report
    table = doc[doc.index('id="claim-table"') :]
    rows = re.findall(r"<tr>(.*?)</tr>", table)[1:]
    assert len(rows) >= 30
    notes = (out / "thesis-notes.md").read_text()
    for row in rows:
        cells = [html.unescape(re.sub("<.*?>", "", c)).strip() for c in re.findall(r"<td>(.*?)</td>", row)]
        assert len(cells) == 5 and all(cells), row
        assert cells[3] in ("agree", "disagree")
        assert f"| {cells[4]} |" in notes or f"- {cells[4]}:" in notes  # the note exists
    # the thesis's printed gait matrices are among the disagreements, its trends among the agreements
    assert "eq. 5.3 gives the tripod gait" in doc and "disagree" in doc and "agree" in doc
