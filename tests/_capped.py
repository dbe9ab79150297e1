"""Run calls in one subprocess whose address space is capped (``RLIMIT_AS``).

A request that allocated before checking its size would end in ``MemoryError`` there (or
in the OOM killer without the cap), never in the ValueError the API promises. Every call of
a test module runs in the same capped process, one after the other: a refused call
allocates nothing, and a starting interpreter (numba loading its cache) costs seconds.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

_LOOP = textwrap.dedent(
    """
    import json as _json, resource as _resource
    from napari_curved_sections._budget import output_budget as _output_budget
    _used = int(open("/proc/self/status").read().split("VmSize:")[1].split()[0]) * 1024
    _cap = _used + {extra}
    _resource.setrlimit(_resource.RLIMIT_AS, (_cap, _cap))
    for _call in {calls!r}:
        try:
            with _output_budget(1 << 30):  # below the cap, as the CLI's fraction of RAM
                exec(_call)
            _res = "returned"
        except ValueError as _exc:
            _res = f"ValueError: {{_exc}}"
        except MemoryError as _exc:
            _res = f"MemoryError: {{_exc}}"
        print(_json.dumps([_call, _res]), flush=True)
    """
)


def run_capped(prelude: str, calls, extra: int) -> dict[str, str]:
    """``{call: outcome}`` of each of ``calls`` (source lines) run after ``prelude`` (which
    compiles what they use) under a cap of ``extra`` bytes above the prelude's address
    space; the outcome is ``"ValueError: …"``, ``"MemoryError: …"`` or ``"returned"``."""
    script = textwrap.dedent(prelude) + _LOOP.format(calls=list(calls), extra=int(extra))
    proc = subprocess.run(
        [sys.executable, "-c", script],
        env={**os.environ, "PYTHONPATH": str(SRC)},
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = dict(json.loads(line) for line in proc.stdout.splitlines() if line.startswith("["))
    missing = [c for c in calls if c not in out]
    assert not missing, (missing, proc.stderr[-3000:])
    return out
