"""Issue 23: few compiled specializations — none per output dtype, order, read-only flag or
literal argument; one chunked path for every volume dtype; no numba parfors; the warm-up's
stages compile every kernel (nothing is left to compile in the napari process)."""

import inspect
import re
import subprocess
import sys
from pathlib import Path

import dask.array as da
import numpy as np
from numba.core import types

from napari_curved_sections import _warmup, sample
from napari_curved_sections.sampling import _kernels
from napari_curved_sections.sampling.chunks import kernel_dtype


def _plain(t):
    """A signature's type without the flags that should never cause a recompile."""
    t = types.unliteral(t)
    if isinstance(t, types.Array) and not t.mutable:
        t = t.copy(readonly=False)
    return t


def test_nothing_compiles_twice_and_one_chunked_path_for_every_dtype():
    # in a fresh process: the dispatchers of this one also hold what other tests compiled
    here = Path(__file__).resolve().parent
    code = f"import sys; sys.path.insert(0, {str(here)!r}); import test_compile as t; t._once()"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]


def _once():
    rng = np.random.default_rng(3)
    pts = rng.uniform(-1, 10, (300, 3))
    for dt in ("uint8", "int16", "float32", "int32", ">i2", "float16", "bool"):
        vol = (rng.random((9, 9, 9)) * 50).astype(dt)
        for v in (vol, da.from_array(vol, chunks=4)):
            for order in (0, 1):
                values, _mask = sample(v, pts, order=order, fill_value=0)
                assert values.dtype == (np.float64 if order else kernel_dtype(vol.dtype))
    # dask volumes of 7 dtypes and numpy ones outside IN_PLACE_DTYPES: one chunked kernel
    assert len(_kernels._gather_chunks.signatures) == 1
    assert len(_kernels._scan_chunks.signatures) == 1
    # in place: one specialization per volume dtype, whatever the order and output
    vol_dtypes = [sig[0].dtype for sig in _kernels._gather_scalar.signatures]
    assert len(vol_dtypes) == len(set(vol_dtypes))
    assert {str(d) for d in vol_dtypes} >= {"uint8", "int16", "float32"}
    assert "int32" not in {str(d) for d in vol_dtypes}  # read through the chunked path
    # every warm-up stage (the package's: napari's Shapes stage is the plugin's), then the
    # same checks on every kernel they compiled (or loaded from the cache)
    for stage in _warmup._default_stages():
        _warmup.run_stage(stage)
    for name, disp in _warmup.kernels():
        plain = {tuple(_plain(t) for t in sig) for sig in disp.signatures}
        assert len(plain) == len(disp.signatures), (name, disp.signatures)
        assert not disp.targetoptions.get("parallel"), name
    # a kernel only called from other kernels is compiled inside them (and has no
    # signature of its own when they come from the cache); every other one was called
    missed = [name for name, disp in _warmup.kernels() if not disp.signatures]
    assert set(missed) <= _callees(), sorted(set(missed) - _callees())


def _callees() -> set[str]:
    """The kernels called by name from another kernel of their module."""
    kernels = _warmup.kernels()
    sources = {name: inspect.getsource(disp.py_func) for name, disp in kernels}
    out = set()
    for name, _disp in kernels:
        module, _, attr = name.rpartition(".")
        call = re.compile(rf"(?<![\w.]){re.escape(attr)}\(")
        for other, src in sources.items():
            if other != name and other.rpartition(".")[0] == module and call.search(src):
                out.add(name)
    return out
