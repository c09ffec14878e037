"""The repository is complete on its own: no file refers to material outside it.

Every tracked text file is searched for references to the method notes and paper source that the
project was developed from (their directory, file names); the formulation as implemented is
docs/FORMULATION.md. The generated C headers must name no file outside the repository either.
"""
from __future__ import annotations

import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
# spelled in pieces so that this file does not match itself
FORBIDDEN = ("../" + "shared", "shared" + "/", "METHOD" + ".md", "resilient-mpc-dos-acc" + ".tex")


def _tracked() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, capture_output=True, check=True).stdout
    return [REPO / p for p in out.decode().split("\0") if p]


def test_no_reference_outside_the_repository():
    hits = []
    for p in _tracked():
        rel = p.relative_to(REPO).as_posix()
        if not p.is_file():
            continue
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for needle in FORBIDDEN:
            for i, line in enumerate(text.splitlines(), 1):
                if needle in line:
                    hits.append(f"{rel}:{i}: {needle}")
    assert not hits, "references to files outside the repository:\n" + "\n".join(hits[:40])


def test_formulation_doc_exists_with_its_sections():
    text = (REPO / "docs" / "FORMULATION.md").read_text()
    for k in range(1, 7):
        assert f"## §{k} " in text, k
