"""The one progress mechanism: a tqdm bar on a stream (stderr), silent when the stream is None.

Every step longer than a couple of seconds (grid points, codegen per (q, N_t), closed-loop runs of the
studies) reports through this function, so the bars look alike and `--quiet` silences them all.
"""
from __future__ import annotations

__all__ = ["progress_bar"]


def progress_bar(total: int, desc: str, stream, unit: str = "it", initial: int = 0):
    """A tqdm bar of `total` steps labelled `desc` on `stream` (None or False: disabled)."""
    from tqdm import tqdm
    return tqdm(total=max(0, int(total)), desc=desc, unit=unit, file=stream if stream else None,
                initial=initial, disable=not stream, dynamic_ncols=True,
                leave=True, mininterval=1.0)
