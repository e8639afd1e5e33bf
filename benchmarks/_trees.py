"""The source trees a side-by-side benchmark compares (``--vs COMMIT``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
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


def run_child(src: Path, cache: str, code: str, *args: str) -> dict:
    """Run ``code`` (Python) with the source tree ``src`` and return the JSON of its last line.

    The kernels compiled (``FLEXARM_JIT=1``, no ahead-of-time module) into ``cache``, or into
    the working tree's own kernel cache if ``cache`` is empty.
    """
    env = {**os.environ, "PYTHONPATH": str(src), "FLEXARM_JIT": "1", "FLEXARM_AOT": "0"}
    if cache:
        env["NUMBA_CACHE_DIR"] = cache
    out = subprocess.run(
        [sys.executable, "-c", code, *args], env=env, stdout=subprocess.PIPE, text=True, check=True
    ).stdout
    return json.loads(out.strip().splitlines()[-1])
