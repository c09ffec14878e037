"""The one exception family of ResMPC: every error a user can cause is a `resmpc.Error`.

The command line prints such an error as one line (`resmpc: error: ...`) and exits with status 2;
the Python API raises it with the same message. Subclasses say which stage refused the input (ConfigError, which names the
field, lives with the config parser: resmpc.offline.config).
"""
from __future__ import annotations

__all__ = ["Error", "ArtifactError", "CodegenError", "BuildError", "LibraryError", "UsageError"]


class Error(Exception):
    """Base of every ResMPC error caused by the input (config, artefact, library, option)."""


class ArtifactError(Error, ValueError):
    """A sets.json that cannot be read, is edited, foreign or inconsistent; the message names the field."""


class CodegenError(Error, ValueError):
    """Sets that cannot be turned into C (nothing certified, broken certificates, bad option)."""


class BuildError(Error, RuntimeError):
    """The C controller cannot be built as asked (missing tool, missing sources, missing horizons)."""


class LibraryError(Error, RuntimeError):
    """A compiled library that cannot be used: missing, not a shared library, other sets, other layout."""


class UsageError(Error, ValueError):
    """A command-line or API argument out of its domain (e.g. --runs 0, --t-final -1)."""
