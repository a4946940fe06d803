"""Every study's committed tables are what its report makes from its committed summary, and the tables a
study's Markdown copies from them are the same (benchmarks/rebuild_tables.py, ``make tables``)."""

from __future__ import annotations

import runpy
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
REBUILD = runpy.run_path(str(ROOT / "benchmarks" / "rebuild_tables.py"))
STUDIES = REBUILD["STUDIES"]


def table_blocks(text: str) -> list[str]:
    """The Markdown tables in ``text``: each run of lines that start with ``|``."""
    blocks, lines = [], []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            lines.append(line)
        elif lines:
            blocks.append("\n".join(lines))
            lines = []
    return blocks


def stale_copies(markdown: str, generated: str) -> list[str]:
    """The tables of ``markdown`` that copy a generated table (the same header and separator lines) but equal
    none of the generated tables with that header."""
    by_header: dict[str, list[str]] = {}
    for block in table_blocks(generated):
        by_header.setdefault("\n".join(block.splitlines()[:2]), []).append(block)
    return [
        block
        for block in table_blocks(markdown)
        if "\n".join(block.splitlines()[:2]) in by_header and block not in by_header["\n".join(block.splitlines()[:2])]
    ]


@pytest.mark.parametrize("study", STUDIES, ids=[study.name for study in STUDIES])
def test_the_committed_tables_are_what_the_committed_summary_gives(study, tmp_path):
    if not study.available:
        pytest.skip(f"{study.docs}/{study.summary} does not exist yet: nothing committed to rebuild from")
    subprocess.run(study.command(tmp_path, testing=True), check=True, capture_output=True)
    for name in study.tables:
        assert (tmp_path / name).read_text() == (ROOT / study.docs / name).read_text(), (
            f"{study.docs}/{name} is not what its summary gives: run `make tables` (or rebuild_tables.py "
            f"{study.name}) and commit the result"
        )
    if study.markdown is not None:  # its copies may be of any study that shares the Markdown (seed sets of one study)
        generated = "\n".join((tmp_path / name).read_text() for name in study.tables)
        for sibling in STUDIES:
            if sibling.markdown == study.markdown and sibling is not study and sibling.available:
                (tmp_path / sibling.name).mkdir()
                subprocess.run(sibling.command(tmp_path / sibling.name, testing=True), check=True, capture_output=True)
                generated += "\n" + "\n".join((tmp_path / sibling.name / name).read_text() for name in sibling.tables)
        assert stale_copies((ROOT / study.markdown).read_text(), generated) == [], (
            f"{study.markdown} copies a table of {study.docs} that differs from it"
        )


def test_a_copy_with_one_number_changed_is_stale():
    generated = "text\n\n| a | b |\n| --- | --- |\n| x | 1.00 |\n\n| a | b |\n| --- | --- |\n| y | 2.00 |\n"
    assert stale_copies("intro\n| a | b |\n| --- | --- |\n| y | 2.00 |\nend", generated) == []
    changed = "| a | b |\n| --- | --- |\n| y | 2.01 |"
    assert stale_copies(f"intro\n{changed}\nend", generated) == [changed]
    assert stale_copies("| c | d |\n| --- | --- |\n| y | 9 |", generated) == []  # not a copy: not checked


def test_a_changed_summary_changes_the_tables(tmp_path):
    report = runpy.run_path(str(ROOT / "benchmarks" / "probabilistic_report.py"))
    docs = ROOT / "docs" / "probabilistic"
    lines = (docs / "trials.csv").read_text().splitlines(keepends=True)
    header = lines[0].rstrip("\n").split(",")
    cells = lines[1].rstrip("\n").split(",")
    cells[header.index("unsafe")] = str(int(cells[header.index("unsafe")]) + 1)  # one more unsafe event
    (tmp_path / "trials.csv").write_text("".join([lines[0], ",".join(cells) + "\n", *lines[2:]]))
    (tmp_path / "runs.csv").write_text((docs / "runs.csv").read_text())
    report["main"](["--from-docs", str(tmp_path), "--out", str(tmp_path)])
    assert (tmp_path / "tables.md").read_text() != (docs / "tables.md").read_text()
