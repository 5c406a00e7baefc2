"""The benchmarks' one table renderer: every value sits under its header."""

import re

from hqpbench.bench.table import render


def _spans(line):
    return [(m.start(), m.end()) for m in re.finditer(r"\S+(?: \S+)*", line)]  # cells: runs of single spaces


def test_columns_align_on_their_headers():
    headers = ["part of a step", "direct median [ms]", "cvxpy p95 [ms]"]
    rows = [["kinematics", 0.477, 30.084], ["total", 12345.678, 0.1]]
    text = render(headers, rows, ["s", ".3f", ".3f"])
    lines = text.splitlines()
    head = _spans(lines[0])
    assert len(head) == 3
    for line in lines[1:]:
        cells = _spans(line)
        assert cells[0][0] == head[0][0]  # text: left-aligned with its header
        assert [c[1] for c in cells[1:]] == [h[1] for h in head[1:]]  # numbers: right-aligned with theirs
    assert "12345.678" in text and "0.100" in text


def test_missing_values_show_a_dash():
    text = render(["name", "value [s]"], [["a", None], ["b", 1.5]], ["s", ".2f"])
    assert text.splitlines()[1].split() == ["a", "-"]
