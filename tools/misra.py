"""MISRA C:2012 check of the fixed C (`make misra`): cppcheck's misra addon on codegen/c/*.c -> build/misra/misra.json.

    python tools/misra.py --out build/misra [--before OLD/misra.json] [--deviations docs/MISRA.md]

cppcheck (2.10 here) is run as `cppcheck --addon=<config> --std=c99 -I generated_c -I codegen/c codegen/c/*.c`
(DAQP's sources and headers are third-party and not analysed: its include folder is not given, so nothing of
it is read). The addon needs the standard's rule texts to name each rule's category; MISRA's texts are not
ours to ship, so this script writes a rule-text-free rule file instead (build/misra/misra_rules.txt: each
rule's number and category, from CATEGORY below, with a placeholder sentence for the text) and the addon
configuration that passes it (build/misra/misra_addon.json). Findings are kept for our files only
(codegen/c/ and the generated headers of generated_c/); each gets the function it is in.

The artefact misra.json: the cppcheck version and command, every finding (rule, category, file, line,
function), the count per rule and per category, and, with --before, the counts of an earlier run (the
"before" column of docs/RESULTS.md). With --deviations, each finding is matched against docs/MISRA.md's
deviation records: `undocumented` lists Mandatory findings, Required findings without a record for their
rule and site, and Advisory rules without a documented deviation (tests/c/test_misra.py requires it empty).
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# MISRA C:2012 (with Amendments 1 and 2) rule categories: the classification only, no rule text.
_M, _R, _A = "Mandatory", "Required", "Advisory"
CATEGORY = {
    "1.1": _R, "1.2": _A, "1.3": _R, "1.4": _R,
    "2.1": _R, "2.2": _R, "2.3": _A, "2.4": _A, "2.5": _A, "2.6": _A, "2.7": _A,
    "3.1": _R, "3.2": _R, "4.1": _R, "4.2": _A,
    "5.1": _R, "5.2": _R, "5.3": _R, "5.4": _R, "5.5": _R, "5.6": _R, "5.7": _R, "5.8": _R, "5.9": _A,
    "6.1": _R, "6.2": _R, "7.1": _R, "7.2": _R, "7.3": _R, "7.4": _R,
    "8.1": _R, "8.2": _R, "8.3": _R, "8.4": _R, "8.5": _R, "8.6": _R, "8.7": _A, "8.8": _R, "8.9": _A,
    "8.10": _R, "8.11": _A, "8.12": _R, "8.13": _A, "8.14": _R,
    "9.1": _M, "9.2": _R, "9.3": _R, "9.4": _R, "9.5": _R,
    "10.1": _R, "10.2": _R, "10.3": _R, "10.4": _R, "10.5": _A, "10.6": _R, "10.7": _R, "10.8": _R,
    "11.1": _R, "11.2": _R, "11.3": _R, "11.4": _A, "11.5": _A, "11.6": _R, "11.7": _R, "11.8": _R, "11.9": _R,
    "12.1": _A, "12.2": _R, "12.3": _A, "12.4": _A, "12.5": _M,
    "13.1": _R, "13.2": _R, "13.3": _A, "13.4": _A, "13.5": _R, "13.6": _M,
    "14.1": _R, "14.2": _R, "14.3": _R, "14.4": _R,
    "15.1": _A, "15.2": _R, "15.3": _R, "15.4": _A, "15.5": _A, "15.6": _R, "15.7": _R,
    "16.1": _R, "16.2": _R, "16.3": _R, "16.4": _R, "16.5": _R, "16.6": _R, "16.7": _R,
    "17.1": _R, "17.2": _R, "17.3": _M, "17.4": _M, "17.5": _A, "17.6": _M, "17.7": _R, "17.8": _A,
    "18.1": _R, "18.2": _R, "18.3": _R, "18.4": _A, "18.5": _A, "18.6": _R, "18.7": _R, "18.8": _R,
    "19.1": _M, "19.2": _A,
    "20.1": _A, "20.2": _R, "20.3": _R, "20.4": _R, "20.5": _A, "20.6": _R, "20.7": _R, "20.8": _R, "20.9": _R,
    "20.10": _A, "20.11": _R, "20.12": _R, "20.13": _R, "20.14": _R,
    "21.1": _R, "21.2": _R, "21.3": _R, "21.4": _R, "21.5": _R, "21.6": _R, "21.7": _R, "21.8": _R, "21.9": _R,
    "21.10": _R, "21.11": _R, "21.12": _A, "21.13": _M, "21.14": _R, "21.15": _R, "21.16": _R, "21.17": _M,
    "21.18": _M, "21.19": _M, "21.20": _M, "21.21": _R,
    "22.1": _R, "22.2": _M, "22.3": _R, "22.4": _M, "22.5": _M, "22.6": _M, "22.7": _R, "22.8": _R, "22.9": _R,
    "22.10": _R,
}
CATEGORIES = (_M, _R, _A)
SOURCES = "codegen/c/*.c"
OURS = ("codegen/c/", "generated_c/")


def rule_key(rule: str) -> tuple[int, int]:
    a, b = rule.split(".")
    return int(a), int(b)


def rule_file_text() -> str:
    """The rule-text-free rule file of the addon (its --rule-texts format: a line 'Rule N.M Category', then
    one line of text, which here only points to the standard)."""
    lines = ["ResMPC: MISRA C:2012 rule categories, without the rule texts (tools/misra.py writes this file)", "",
             "Appendix A Summary of guidelines", ""]
    for r in sorted(CATEGORY, key=rule_key):
        lines += [f"Rule {r} {CATEGORY[r]}", f"MISRA C:2012 Rule {r} ({CATEGORY[r]}): text in the standard", ""]
    return "\n".join(lines + ["Appendix B", ""])


def _addon_script() -> Path:
    """The installed cppcheck's misra.py (next to the executable's data, or the Debian lib folder)."""
    exe = shutil.which("cppcheck")
    if exe is None:
        raise SystemExit("cppcheck is not installed (Debian: apt-get install cppcheck; `make setup` does it)")
    cands = [Path(exe).resolve().parent / "addons", Path("/usr/lib/x86_64-linux-gnu/cppcheck/addons"),
             Path("/usr/lib/cppcheck/addons"), Path("/usr/share/cppcheck/addons")]
    cands += sorted(Path("/usr/lib").glob("*/cppcheck/addons"))
    for d in cands:
        if (d / "misra.py").is_file():
            return d / "misra.py"
    raise SystemExit(f"cppcheck's misra addon (misra.py) was not found in {', '.join(map(str, cands))}")


def _functions(path: Path) -> list[tuple[int, int, str]]:
    """(first line, last line, name) of every function definition in a C file: a name at column 0 followed by
    '(', the definition's '{' and its closing '}' at column 0."""
    out = []
    lines = path.read_text().splitlines()
    head = re.compile(r"^(?:static\s+|const\s+|unsigned\s+|inline\s+)*[A-Za-z_][\w\s\*]*?\b([A-Za-z_]\w*)\s*\(")
    for i, line in enumerate(lines):
        m = head.match(line)
        if m and not line.rstrip().endswith(";") and not line.startswith(("#", " ", "\t", "/")):
            for j in range(i, min(i + 12, len(lines))):
                if lines[j].startswith("{"):
                    end = next((k for k in range(j + 1, len(lines)) if lines[k].startswith("}")), len(lines) - 1)
                    out.append((i + 1, end + 1, m.group(1)))
                    break
                if lines[j].rstrip().endswith(";"):
                    break
    return out


def _function_at(funcs: list[tuple[int, int, str]], line: int) -> str:
    for first, last, fn in funcs:
        if first <= line <= last:
            return fn
    return "(file scope)"


def run_cppcheck(out: Path) -> tuple[list[dict], dict]:
    """Run the addon; (findings in our files, run info)."""
    out.mkdir(parents=True, exist_ok=True)
    rules = out / "misra_rules.txt"
    rules.write_text(rule_file_text())
    addon = out / "misra_addon.json"
    addon.write_text(json.dumps({"script": str(_addon_script()), "args": [f"--rule-texts={rules.resolve()}"]},
                                indent=1) + "\n")
    cache = out / "cache"
    if cache.exists():
        shutil.rmtree(cache)            # a fresh analysis every time (no stale dump)
    cache.mkdir()
    files = sorted(str(p.relative_to(ROOT)) for p in ROOT.glob(SOURCES))
    cmd = ["cppcheck", f"--addon={addon}", "--std=c99", "--xml", "--quiet", f"--cppcheck-build-dir={cache}",
           "-I", "generated_c", "-I", "codegen/c", *files]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"cppcheck failed (exit {p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")
    root = ET.fromstring(p.stderr)
    version = root.find("cppcheck").get("version") if root.find("cppcheck") is not None else "?"
    funcs: dict[str, list] = {}
    findings, seen, unknown = [], set(), set()
    for err in root.iter("error"):
        eid = err.get("id", "")
        if not eid.startswith("misra-c2012-"):
            if eid not in ("missingInclude", "missingIncludeSystem", "checkersReport"):
                unknown.add(eid)       # cppcheck's own findings: none expected (tests/c/test_static_analysis.py)
            continue
        rule = eid.removeprefix("misra-c2012-")
        loc = err.find("location")
        f = str(Path(loc.get("file"))).replace("\\", "/") if loc is not None else "?"
        if f.startswith(str(ROOT) + "/"):
            f = f[len(str(ROOT)) + 1:]
        if not f.startswith(OURS):
            continue
        line = int(loc.get("line", 0))
        if f not in funcs:
            funcs[f] = _functions(ROOT / f) if (ROOT / f).is_file() else []
        key = (rule, f, line, loc.get("column"))
        if key in seen:
            continue
        seen.add(key)
        findings.append({"rule": rule, "category": CATEGORY.get(rule, "Undefined"), "file": f, "line": line,
                         "function": _function_at(funcs[f], line)})
    findings.sort(key=lambda d: (rule_key(d["rule"]), d["file"], d["line"]))
    return findings, {"cppcheck_version": version, "command": " ".join(cmd), "files": files,
                      "other_cppcheck_ids": sorted(unknown)}


def counts(findings: list[dict]) -> dict:
    c: dict[str, int] = {}
    for d in findings:
        c[d["rule"]] = c.get(d["rule"], 0) + 1
    return {r: c[r] for r in sorted(c, key=rule_key)}


def read_deviations(md: Path) -> tuple[dict, set]:
    """docs/MISRA.md's deviation records: ({(rule, file, function): id} of the Required-rule site records,
    {rule} of the documented Advisory deviations). Rows: `| R-n | 2.2, 9.2 | codegen/c/x.c: fn1, fn2; other.c: (file
    scope) | ... |` and
    `| 12.1 | why | where |` in the tables under the headings "Required-rule deviations" and
    "Advisory-rule deviations"."""
    sites, advisory, part = {}, set(), None
    for line in md.read_text().splitlines():
        if line.startswith("#"):
            part = ("req" if "Required-rule deviations" in line else
                    "adv" if "Advisory-rule deviations" in line else None)
            continue
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")] if line.startswith("|") else []
        if part == "req" and len(cells) >= 4 and re.fullmatch(r"R-\d+", cells[0]):
            for site in cells[2].split(";"):
                f, _, fns = site.strip().strip("`").partition(":")
                for fn in (fns.split(",") if fns.strip() else ["(file scope)"]):
                    for rule in cells[1].split(","):
                        sites[(rule.strip(), f.strip(), fn.strip().strip("`"))] = cells[0]
        if part == "adv" and len(cells) >= 3 and re.fullmatch(r"\d+\.\d+", cells[0]):
            advisory.add(cells[0])
    return sites, advisory


def undocumented(findings: list[dict], md: Path) -> list[str]:
    """What docs/MISRA.md does not cover: every Mandatory finding, every Required finding without a record
    for its (rule, file, function), every Advisory rule with findings but no documented deviation, and every
    rule of unknown category."""
    sites, advisory = read_deviations(md)
    out = []
    for d in findings:
        where = f"{d['file']}:{d['line']} ({d['function']})"
        if d["category"] == _M:
            out.append(f"Mandatory {d['rule']} at {where}")
        elif d["category"] == _R and (d["rule"], d["file"], d["function"]) not in sites:
            out.append(f"Required {d['rule']} at {where}: no deviation record for this rule and site")
        elif d["category"] not in CATEGORIES:
            out.append(f"rule {d['rule']} of unknown category at {where}")
    for r in sorted({d["rule"] for d in findings if d["category"] == _A} - advisory, key=rule_key):
        out.append(f"Advisory {r}: findings but no documented deviation")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "build" / "misra"))
    ap.add_argument("--before", default=None, help="an earlier run's misra.json: its counts become 'before'")
    ap.add_argument("--deviations", default=str(ROOT / "docs" / "MISRA.md"))
    a = ap.parse_args(argv)
    out = Path(a.out)
    findings, info = run_cppcheck(out)
    c = counts(findings)
    rules = set(c)
    if a.before:
        rules |= set(json.loads(Path(a.before).read_text()).get("counts", {}))
    doc = dict(info, findings=findings, counts=c, categories={r: CATEGORY.get(r, "Undefined") for r in
                                                              sorted(rules, key=rule_key)},
               by_category={k: sum(1 for d in findings if d["category"] == k) for k in CATEGORIES})
    try:
        doc["commit"] = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                                       check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        doc["commit"] = None
    if a.before:
        b = json.loads(Path(a.before).read_text())
        doc["before"] = {"commit": b.get("commit"), "counts": b.get("counts", {}), "by_category": b.get("by_category")}
    md = Path(a.deviations)
    doc["undocumented"] = undocumented(findings, md) if md.is_file() else [f"{md} does not exist"]
    (out / "misra.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(f"misra: {len(findings)} findings ({', '.join(f'{k} {v}' for k, v in doc['by_category'].items())}) "
          f"in {len(info['files'])} files -> {out / 'misra.json'}")
    print("  per rule: " + ", ".join(f"{r} x{n}" for r, n in c.items()))
    for u in doc["undocumented"]:
        print(f"  not covered by {md.name}: {u}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
