"""Shared helpers of the benchmarks: machine description, JSON output, peak memory."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"


def git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                             cwd=Path(__file__).resolve().parent, timeout=10)
        return out.stdout.strip() or None if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def machine() -> dict[str, Any]:
    """The bench suite's machine description, plus the commit, the memory and the device."""
    from pointstyle.apps.runs import machine_info

    mem = None
    try:
        mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2 ** 30
    except (ValueError, OSError):
        pass
    return {"commit": git_commit(), **machine_info(), "memory_gib": mem, "device": "cpu"}


def peak_rss_gib() -> float:
    """Peak resident memory of this process so far, GiB (``VmHWM``; ``ru_maxrss`` survives exec on Linux)."""
    from pointstyle.apps.runs import peak_rss_gib as _peak

    return _peak()


def write_json(name: str, data: dict[str, Any]) -> Path:
    """Write ``results/<name>`` atomically (``pointstyle.ops.files.write_json``), replacing an older one."""
    from pointstyle.ops.files import write_json as _write

    RESULTS.mkdir(parents=True, exist_ok=True)
    return _write(data, RESULTS / name, force=True)



def parse_fields(items) -> dict[str, Any]:
    """``["KEY=VALUE", ...]`` as StyleConfig fields, each value read as a Python literal (else a string)."""
    import ast

    fields: dict[str, Any] = {}
    for item in items:
        key, _, value = item.partition("=")
        try:
            fields[key.strip()] = ast.literal_eval(value.strip())
        except (ValueError, SyntaxError):
            fields[key.strip()] = value.strip()
    return fields
