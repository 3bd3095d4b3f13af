"""Regenerate the generated tables of docs/workbench.md (the run-log schema and the score table)
from the code that defines them: ``python -m tools.workbench_docs``. A test checks the docs."""

from __future__ import annotations

import re
from pathlib import Path

from tools.run_log import schema_markdown
from tools.scoring import scores_markdown

DOCS = Path(__file__).resolve().parents[1] / "docs" / "workbench.md"
SECTIONS = {"run-log-schema": schema_markdown, "score-table": scores_markdown}


def regenerate(text: str) -> str:
    """``text`` with each ``<!-- begin NAME -->...<!-- end NAME -->`` section rewritten."""
    for name, make in SECTIONS.items():
        pattern = re.compile(rf"(<!-- begin {name} -->\n).*?(<!-- end {name} -->)", re.S)
        text, n = pattern.subn(lambda m, make=make: m.group(1) + make() + m.group(2), text)
        if n != 1:
            raise ValueError(f"docs/workbench.md: no section {name}")
    return text


def main() -> None:
    DOCS.write_text(regenerate(DOCS.read_text()))
    print(DOCS)


if __name__ == "__main__":
    main()
