"""The one entry point: a Config in, a Result out (CLI, reproduce, sweeps and the Python API)."""

from __future__ import annotations

from flexarm.simulate import run_config, simulate

__all__ = ["run_config", "simulate"]
