"""The limits are documented where a user looks for them: every field of
:class:`kb_expect.base.limits.Limits` has a row in docs/interfaces.md with its default."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

from kb_expect.base.limits import DEFAULT_LIMITS, Limits

DOC = Path(__file__).resolve().parents[2] / "docs" / "interfaces.md"


def _rows() -> dict[str, str]:
    text = DOC.read_text(encoding="utf-8")
    section = text[text.index("## Limits"):]
    section = section[:section.index("\n## ", 1)]
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and cells[0].startswith("`"):
            names = re.findall(r"`(\w+)`", cells[0])
            values = [v.strip() for v in re.sub(r"\(.*?\)", "", cells[1]).split(",")]
            for name, value in zip(names, values, strict=True):
                rows[name] = value
    return rows


def test_every_limit_is_documented_with_its_default() -> None:
    rows = _rows()
    assert set(rows) == {f.name for f in dataclasses.fields(Limits)}
    for name, cell in rows.items():
        number = float(cell.split()[0])
        assert number == getattr(DEFAULT_LIMITS, name) or \
            abs(number - getattr(DEFAULT_LIMITS, name)) < 1e-5, name
