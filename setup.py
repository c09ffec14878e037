"""Build-time hook of the resmpc package (the metadata is in pyproject.toml).

A wheel (`pip install .`, `pip wheel .`, `python -m build`) must carry everything the C build chain needs, so
build_py adds two folders to the package `resmpc.codegen` (next to the fixed C, codegen/c/, already package data):

  cmake_project/   the repository's CMakeLists.txt and cmake/*.cmake (+ resmpcConfig.cmake.in), copied at build
                   time (never duplicated in git)
  daqp/            DAQP's C sources (csrc/src/*.c, csrc/include/*.h, LICENSE, DAQP_SOURCE.json): the PyPI source
                   distribution daqp==DAQP_VERSION, fetched by this build with `pip download`, checked against
                   DAQP_SHA256 (both pinned in offline/daqp_settings.py), unpacked here. Never from the checkout's build/,
                   never committed. RESMPC_DAQP_SDIST=/path/daqp-<version>.tar.gz uses that file instead of the
                   download (still sha256-checked), e.g. for a machine without access to PyPI.

An editable install (`pip install -e .`) adds nothing: resmpc.codegen.build then uses the checkout (its root
CMakeLists.txt and build/daqp_sdist/ of `make daqp`).
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py as _build_py

ROOT = Path(__file__).resolve().parent


def _pin() -> tuple[str, str]:
    text = (ROOT / "offline" / "daqp_settings.py").read_text()
    version = re.search(r'^DAQP_VERSION = "([0-9.]+)"$', text, re.M)
    sha = re.search(r'^DAQP_SHA256 = "([0-9a-f]{64})"$', text, re.M)
    if not (version and sha):
        raise RuntimeError("offline/daqp_settings.py lost its DAQP_VERSION / DAQP_SHA256 lines")
    return version.group(1), sha.group(1)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 16), b""):
            h.update(block)
    return h.hexdigest()


def _download_sdist(version: str, dest: Path) -> Path:
    """daqp-<version>.tar.gz from PyPI by pip (the build environment has pip: pyproject's build requires)."""
    cmd = [sys.executable, "-m", "pip", "download", f"daqp=={version}", "--no-binary", "daqp", "--no-deps",
           "--disable-pip-version-check", "-d", str(dest)]
    p = subprocess.run(cmd, capture_output=True, text=True)
    found = sorted(dest.glob(f"daqp-{version}.tar.gz"))
    if p.returncode != 0 or not found:
        raise RuntimeError(f"resmpc build: could not download DAQP {version}'s source distribution from PyPI "
                           f"({' '.join(cmd)} exit {p.returncode}):\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}\n"
                           f"Set RESMPC_DAQP_SDIST=/path/daqp-{version}.tar.gz to use a local copy.")
    return found[0]


def add_daqp(pkg: Path) -> None:
    """DAQP's csrc/ (+ LICENSE) into pkg/daqp/ from the pinned, hash-checked sdist."""
    version, sha = _pin()
    out = pkg / "daqp"
    with tempfile.TemporaryDirectory(prefix="resmpc_daqp_") as tmp:
        local = os.environ.get("RESMPC_DAQP_SDIST")
        sdist = Path(local) if local else _download_sdist(version, Path(tmp))
        got = _sha256(sdist)
        if got != sha:
            raise RuntimeError(f"resmpc build: {sdist} has sha256 {got}, expected {sha} (daqp {version}): refusing it")
        top = f"daqp-{version}/"
        if out.exists():
            shutil.rmtree(out)
        with tarfile.open(sdist, "r:gz") as tar:
            for m in tar.getmembers():
                rel = m.name[len(top):] if m.name.startswith(top) else None
                if not m.isfile() or rel is None or ".." in Path(rel).parts:
                    continue
                if rel == "LICENSE" or (rel.startswith(("csrc/src/", "csrc/include/")) and rel.endswith((".c", ".h"))):
                    target = out / rel
                    target.parent.mkdir(parents=True, exist_ok=True)
                    target.write_bytes(tar.extractfile(m).read())
    if not (out / "csrc" / "src" / "daqp.c").is_file():
        raise RuntimeError(f"resmpc build: {sdist.name} has no csrc/src/daqp.c")
    (out / "DAQP_SOURCE.json").write_text(json.dumps(
        {"name": "daqp", "version": version, "sdist_sha256": sha,
         "source": f"PyPI sdist daqp-{version}.tar.gz (pip download daqp=={version} --no-binary daqp), csrc/"},
        indent=1) + "\n")


def add_cmake_project(pkg: Path) -> None:
    """The repository's CMake project into pkg/cmake_project/ (CMakeLists.txt, cmake/*.cmake, cmake/*.in, cmake/*.map)."""
    out = pkg / "cmake_project"
    if out.exists():
        shutil.rmtree(out)
    (out / "cmake").mkdir(parents=True)
    if not (ROOT / "CMakeLists.txt").is_file():
        raise RuntimeError(f"resmpc build: {ROOT}/CMakeLists.txt is missing (an sdist without it: see MANIFEST.in)")
    shutil.copy2(ROOT / "CMakeLists.txt", out / "CMakeLists.txt")
    for f in sorted((ROOT / "cmake").iterdir()):
        if f.suffix in (".cmake", ".in", ".map"):
            shutil.copy2(f, out / "cmake" / f.name)


class build_py(_build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return                       # editable: resmpc.codegen.build uses the checkout
        pkg = Path(self.build_lib) / "resmpc" / "codegen"
        add_cmake_project(pkg)
        add_daqp(pkg)


setup(cmdclass={"build_py": build_py})
