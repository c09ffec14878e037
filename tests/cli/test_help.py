"""`resmpc --help`, every subcommand's --help and --version: exit 0, no traceback (a help string with a stray
'%' crashed argparse before)."""
from __future__ import annotations

import subprocess
import sys

import pytest

from resmpc.runtime.cli import SUBCOMMANDS, build_parser


def _run(*args):
    return subprocess.run([sys.executable, "-m", "resmpc.runtime.cli", *args], capture_output=True, text=True,
                          timeout=120)


def test_top_level_help_and_version():
    import resmpc
    p = _run("--help")
    assert p.returncode == 0 and "Traceback" not in p.stderr, p.stderr
    for name in SUBCOMMANDS:
        assert name in p.stdout
    v = _run("--version")
    assert v.returncode == 0 and v.stdout.strip() == f"resmpc {resmpc.__version__}"


def test_the_parser_registers_every_subcommand_module():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert sorted(sub.choices) == sorted(SUBCOMMANDS)


@pytest.mark.parametrize("name", SUBCOMMANDS)
def test_subcommand_help(name, capsys):
    from resmpc.runtime.cli import main
    with pytest.raises(SystemExit) as e:
        main([name, "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: resmpc {name}") and "--" in out
