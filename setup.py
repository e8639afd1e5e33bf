"""Build hook: flexarm's kernels compiled ahead of time into the installed package.

``pip install .`` runs :func:`flexarm._compile.build` after copying the sources, so that a new
user's first run starts in a second instead of a minute of numba compiling (see the module's
docstring and docs/performance.md, "Compiled at install").  It adds about four and a half
minutes to the install on two cores.  ``FLEXARM_AOT=0 pip install .`` skips it; a failed build
(no C compiler, say) only warns: the kernels then compile at first use, as before.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

from setuptools import Distribution, setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent


class BuildPyAOT(build_py):
    """build_py, then the ahead-of-time kernel module beside the copied sources."""

    def run(self) -> None:
        """Copy the sources, then compile the kernels (unless ``FLEXARM_AOT=0``)."""
        super().run()
        target = (
            HERE / "src" / "flexarm" if self.editable_mode else Path(self.build_lib) / "flexarm"
        )
        cache = tempfile.mkdtemp(prefix="flexarm-aot-")
        os.environ["NUMBA_CACHE_DIR"] = cache  # the build's JIT cache: thrown away after
        sys.path.insert(0, str(HERE / "src"))
        try:
            from flexarm import _aot, _compile, _jit

            if not (_jit.ENABLED and _aot.USE):  # the switches as flexarm reads them
                print(
                    "flexarm: FLEXARM_AOT=0 or FLEXARM_JIT=0, kernels compile at first use",
                    file=sys.stderr,
                )
                return
            print("flexarm: compiling the kernels ahead of time (about 4-5 min)", file=sys.stderr)
            _compile.build(target, say=lambda s: print(s, file=sys.stderr))
        except Exception as exc:  # noqa: BLE001 - any failure leaves the JIT path, never a broken install
            print(
                f"flexarm: WARNING: ahead-of-time kernels not built ({type(exc).__name__}: {exc}); "
                "they will compile at first use",
                file=sys.stderr,
            )
        finally:
            sys.path.remove(str(HERE / "src"))
            shutil.rmtree(cache, ignore_errors=True)


class BinaryDistribution(Distribution):
    """The wheel holds a compiled module: tag it for this platform, not py3-none-any."""

    def has_ext_modules(self) -> bool:
        """True: a platform wheel."""
        return True


setup(cmdclass={"build_py": BuildPyAOT}, distclass=BinaryDistribution)
