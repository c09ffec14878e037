"""The one file writer of code generation: atomic, mtime-preserving, with a sha256 manifest.

`write_files(files, out_dir)` writes every file into a temporary directory next to out_dir, then
moves them into place: a fresh out_dir is one rename; into an existing one only the changed files are
replaced (unchanged files keep their mtime, so CMake rebuilds nothing) and files that the previous run
wrote (listed in its manifest) but this run does not are removed. Foreign files are left alone. A failure
before the move leaves out_dir untouched. The manifest (MANIFEST_NAME) pins every file by sha256;
`check_manifest(out_dir)` verifies a directory against it (CI and tests use it for derived tables that
are not committed).
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

from resmpc.offline.artifact import ordinary_mode

__all__ = ["MANIFEST_NAME", "write_files", "read_manifest", "check_manifest", "sha256_text"]

MANIFEST_NAME = "resmpc_codegen.json"


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def read_manifest(out_dir: str | Path) -> dict:
    """The manifest of a generated directory ({} when there is none)."""
    p = Path(out_dir) / MANIFEST_NAME
    return json.loads(p.read_text()) if p.is_file() else {}


def check_manifest(out_dir: str | Path) -> list[str]:
    """Files of out_dir's manifest that are missing or differ from their sha256 ([] = all match)."""
    out, man = Path(out_dir), read_manifest(out_dir)
    if not man:
        return [MANIFEST_NAME]
    bad = []
    for name, sha in sorted(man["files"].items()):
        p = out / name
        if not p.is_file() or hashlib.sha256(p.read_bytes()).hexdigest() != sha:
            bad.append(name)
    return bad


def write_files(files: dict[str, str], out_dir: str | Path, *, meta: dict | None = None,
                prune: bool = True) -> Path:
    """Write files ({name: ASCII text}) and, with meta, the manifest {meta..., files: {name: sha256}}.

    prune: remove the files the previous manifest listed that are no longer generated."""
    out = Path(out_dir)
    out.parent.mkdir(parents=True, exist_ok=True)
    files = dict(files)
    if meta is not None:
        doc = {**meta, "files": {k: sha256_text(v) for k, v in sorted(files.items())}}
        files[MANIFEST_NAME] = json.dumps(doc, indent=1, sort_keys=True) + "\n"
    old = read_manifest(out) if prune and out.is_dir() else {}
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.codegen."))
    os.chmod(tmp, ordinary_mode(0o777))      # an ordinary folder once renamed, not mkdtemp's private 0700
    try:
        for name in sorted(files):
            if "/" in name or name.startswith("."):
                raise ValueError(f"generated file name {name!r} must be a plain file name")
            with open(tmp / name, "w", encoding="ascii", newline="\n") as f:
                f.write(files[name])
        if not out.exists():
            os.replace(tmp, out)                 # fresh output: one atomic rename
            tmp = None
            return out
        for name in sorted(files):               # existing output: replace our changed files one by one
            dst = out / name
            if dst.is_file() and dst.read_bytes() == (tmp / name).read_bytes():
                continue                         # unchanged: keep the mtime (no needless C rebuild)
            os.replace(tmp / name, dst)
        for name in sorted(set(old.get("files", {})) - set(files)):
            (out / name).unlink(missing_ok=True)  # ours from the previous run, no longer generated
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return out
