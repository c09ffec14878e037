"""ResMPC's exceptions: every error the package raises on purpose derives from `Error`.

    Error          base class (catch this to catch any ResMPC error)
    BuildError     the C controller cannot be configured, built, installed or exported
                   (resmpc.codegen.build): no CMake, no DAQP sources, missing generated data, ...
"""
from __future__ import annotations

__all__ = ["Error", "BuildError"]


class Error(Exception):
    """Base class of ResMPC's errors."""


class BuildError(Error):
    """The C controller cannot be built: the message names exactly what is missing or what failed."""
