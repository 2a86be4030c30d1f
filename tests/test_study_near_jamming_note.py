"""The reproduce report's paragraph beside the study's near-jamming a = 2 and b = 2 (issue 26)."""
from granograph.study.report import NEAR_JAMMING_SECTION, _near_jamming_note


def _row(quantity):
    return {"quantity": quantity, "study": 2.0, "granograph": 1.7, "error": 0.02, "sigmas": 15.0, "where": "jam"}


def test_the_note_stands_beside_a_near_jamming_row_and_links_the_section():
    lines = _near_jamming_note([_row("a near jamming (m = 24)"), _row("a at phi = 0.95 (m = 24)")])
    text = "\n".join(lines)
    assert lines[0] == "" and NEAR_JAMMING_SECTION in text
    assert "None gives a = b = 2 independent of m" in text
    assert _near_jamming_note([_row("b in alpha = C + b N'/Gamma_N (m = 8)")])


def test_no_note_without_near_jamming_rows():
    assert _near_jamming_note([_row("a at phi = 0.95 (m = 24)")]) == []
