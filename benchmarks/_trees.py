"""The source trees a side-by-side benchmark compares (``--vs COMMIT``)."""

from __future__ import annotations

import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@contextmanager
def trees(tmp: str, vs: str | None) -> Iterator[dict[str, Path]]:
    """``{"working tree": src, vs: src of a git worktree of commit vs}`` (``vs`` only if given).

    The worktree is made under ``tmp`` and removed on leaving the block, whatever happens.
    """
    out = {"working tree": ROOT / "src"}
    wt = Path(tmp) / "vs"
    if vs:
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "-q", "--detach", str(wt), vs], check=True
        )
        out[vs] = wt / "src"
    try:
        yield out
    finally:
        if vs:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(wt)], check=False
            )
