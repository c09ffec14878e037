"""MISRA C:2012 with cppcheck's misra addon (tools/misra.py, `make misra`) over the fixed C (codegen/c/*.c).

Properties that keep the code where docs/MISRA.md says it is: no finding of a Mandatory rule; every
finding of a Required rule is a deviation record of docs/MISRA.md (its rule at its file and function);
every Advisory rule with findings is a documented deviation; no rule has more findings than in
tests/c/misra_ceiling.json (the counts when the deviations were last reviewed: lower them when a change
removes findings, never raise them without a new review); and the rule file handed to the addon carries
the categories only, no rule text.
"""
from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.c, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))
import misra  # noqa: E402


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    if shutil.which("cppcheck") is None:
        pytest.fail("cppcheck not available: install it (Debian: cppcheck; `make setup` does)")
    out = tmp_path_factory.mktemp("misra")
    findings, info = misra.run_cppcheck(out)
    return findings, info, out


def test_no_mandatory_and_every_other_finding_is_a_documented_deviation(run):
    findings, info, _ = run
    assert info["files"] == sorted(str(p.relative_to(REPO)) for p in REPO.glob("codegen/c/*.c"))
    assert not [d for d in findings if d["category"] == "Mandatory"]
    missing = misra.undocumented(findings, REPO / "docs" / "MISRA.md")
    assert missing == [], "\n".join(missing)


def test_counts_do_not_grow(run):
    findings, _, _ = run
    ceiling = json.loads((REPO / "tests" / "c" / "misra_ceiling.json").read_text())
    got = misra.counts(findings)
    grown = {r: (n, ceiling.get(r, 0)) for r, n in got.items() if n > ceiling.get(r, 0)}
    assert not grown, f"findings per rule above tests/c/misra_ceiling.json (now, ceiling): {grown}"


def test_rule_file_has_categories_only(run):
    _, _, out = run
    lines = [ln for ln in (out / "misra_rules.txt").read_text().splitlines() if ln]
    rules = [ln for ln in lines if ln.startswith("Rule ")]
    assert len(rules) == len(misra.CATEGORY)
    texts = [ln for ln in lines if ln.startswith("MISRA C:2012 Rule ")]
    assert all(t.endswith(": text in the standard") for t in texts) and len(texts) == len(rules)
