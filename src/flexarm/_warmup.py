"""The background compile of a first run: ``python -m flexarm._warmup CACHE_DIR``.

Started by :func:`flexarm._cache.start_warmup` (which holds the cache's lock for it) in a
process of its own with ``FLEXARM_JIT=1``, at low priority: it runs the paper's example once
with every output, which compiles the kernels a run, its summary and its dataset call into
the cache, then marks the cache warm (``warmup.done``) and releases the lock.  A failure is
recorded in ``warmup.failed`` (the traceback is in ``warmup.log``): later processes then
compile in-process instead of starting it again.  Nothing imports this module at run time.
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback
from pathlib import Path


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def work() -> None:
    """The runs whose kernels a first session needs: the paper's example, every output."""
    import warnings

    import flexarm
    from flexarm.config import packaged_config

    warnings.simplefilter("ignore")  # the example's own warnings are the user's runs' to give
    cfg = flexarm.load(packaged_config())
    result = flexarm.run(cfg)
    flexarm.summarize(result)
    result.ds  # noqa: B018 - the dataset's kernels


def main(argv: list[str]) -> int:
    """Compile into the cache ``argv[0]``; 0 on success."""
    where = Path(argv[0])
    lock, done, failed = where / "warmup.lock", where / "warmup.done", where / "warmup.failed"
    try:
        os.nice(10)
    except (AttributeError, OSError):  # pragma: no cover - not on this platform
        pass
    t0 = time.perf_counter()
    try:
        work()
    except BaseException:  # noqa: BLE001 - recorded, and the lock released, whatever it is
        traceback.print_exc()
        _atomic_write(failed, traceback.format_exc())
        lock.unlink(missing_ok=True)
        return 1
    seconds = time.perf_counter() - t0
    record: dict[str, float] = {"seconds": round(seconds, 2)}
    try:
        import resource

        record["peak_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)
    except ImportError:  # pragma: no cover - not POSIX
        pass
    _atomic_write(done, json.dumps(record) + "\n")  # warm before the lock goes
    lock.unlink(missing_ok=True)
    print(f"flexarm: kernels compiled in {seconds:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
