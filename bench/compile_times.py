"""Kernel compile times, cold (an empty offline cache) and warm (the cache the cold run filled).

Each run is a fresh Python process (:mod:`bench.compile_probe`), so nothing
compiled in this process counts; the cache lives in a temporary folder, so
the user's own cache is neither used nor touched.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path


def measure(names: list[str], width: int, height: int) -> dict[str, dict[str, float]]:
    """{name: {"cold_s": ..., "warm_s": ...}} plus {"startup": ...} (import and ti.init)."""
    root = Path(__file__).resolve().parent.parent
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(root)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    with tempfile.TemporaryDirectory(prefix="ember-bench-cache-") as cache:
        runs = []
        for _ in range(2):
            result = subprocess.run([sys.executable, "-m", "bench.compile_probe", cache, str(width), str(height),
                                     *names], capture_output=True, text=True, env=env, cwd=root)
            if result.returncode != 0:
                raise RuntimeError(f"compile probe failed: {result.stderr.strip().splitlines()[-1:]}")
            runs.append(json.loads(result.stdout.strip().splitlines()[-1]))
        cached = sum(1 for _ in Path(cache).rglob("*") if _.is_file())
    cold, warm = runs
    out = {name: {"cold_s": cold[name], "warm_s": warm[name]} for name in names}
    out["startup"] = {"cold_s": cold["startup_s"], "warm_s": warm["startup_s"]}
    out["cache_files"] = cached
    return out
