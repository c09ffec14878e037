"""Offline set engine (paper Algorithm 1)."""
