"""ResMPC: resilient robust MPC against actuator DoS, with generated embedded C.

The sub-packages live in the repository's top-level folders `offline/`,
`codegen/` and `runtime/` and are mapped here by pyproject.toml.
"""
__version__ = "0.1.0"
