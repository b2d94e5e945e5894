"""Compiled JIT libraries in the private build cache: loaded only when trusted.

A planted, loosened or truncated library is recompiled (and replaced), never loaded; a
cache folder someone else could write is refused. Every case checks the numbers of the
library it ends up with against the interpreted function.
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from ocp.cache import CacheSecurityError
from ocp.jit import (
    MAX_PENDING,
    JitOptions,
    SourceTooLargeError,
    compile_function,
    compile_in_background,
    load_library,
)

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")

X = ca.SX.sym("x", 3)
F = ca.Function("jit_cache_probe", [X], [ca.cos(X) * ca.sumsqr(X)])
V = np.array([0.3, -1.2, 2.0])


def _same_numbers(fn: ca.Function) -> bool:
    return bool(np.allclose(np.asarray(fn(V)), np.asarray(F(V)), rtol=1e-14, atol=0.0))


def test_library_goes_to_a_private_folder_with_a_record(tmp_path: Path) -> None:
    a = compile_function(F, JitOptions(cache_dir=tmp_path))
    assert not a.cached and a.library.parent == tmp_path / "jit"
    assert stat.S_IMODE(os.stat(tmp_path / "jit").st_mode) == 0o700
    assert stat.S_IMODE(os.stat(a.library).st_mode) == 0o600
    record = Path(str(a.library) + ".json").read_text()
    assert '"compiler": "gcc"' in record and '"-O2"' in record and ca.__version__ in record
    b = compile_function(F, JitOptions(cache_dir=tmp_path))
    assert b.cached and _same_numbers(b.function)


def test_default_cache_is_the_arpo_cache_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("ARPO_CACHE", str(tmp_path / "c"))
    a = compile_function(F)
    assert a.library.parent == tmp_path / "c" / "jit"


def test_planted_library_is_recompiled_not_loaded(tmp_path: Path) -> None:
    a = compile_function(F, JitOptions(cache_dir=tmp_path))
    # someone replaces the library with other code of the right name, loosening it
    g = ca.Function("jit_cache_probe", [X], [ca.sin(X) + 1.0])
    other = compile_function(g, JitOptions(cache_dir=tmp_path / "elsewhere"))
    a.library.unlink()  # (a new file: the loaded library's pages stay mapped)
    shutil.copyfile(other.library, a.library)
    os.chmod(a.library, 0o666)
    b = compile_function(F, JitOptions(cache_dir=tmp_path))
    assert not b.cached and _same_numbers(b.function)
    assert stat.S_IMODE(os.stat(a.library).st_mode) == 0o600


def test_library_not_matching_its_record_is_recompiled(tmp_path: Path) -> None:
    a = compile_function(F, JitOptions(cache_dir=tmp_path))
    data = a.library.read_bytes()
    a.library.unlink()
    a.library.write_bytes(data[: len(data) // 3])  # truncated
    os.chmod(a.library, 0o600)
    b = compile_function(F, JitOptions(cache_dir=tmp_path))
    assert not b.cached and _same_numbers(b.function)
    assert compile_function(F, JitOptions(cache_dir=tmp_path)).cached


def test_other_flags_do_not_reuse_a_library(tmp_path: Path) -> None:
    a = compile_function(F, JitOptions(cache_dir=tmp_path))
    b = compile_function(F, JitOptions(cache_dir=tmp_path, flags=("-O1",)))
    assert not b.cached and b.library != a.library


def test_cache_folder_of_another_user_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    compile_function(F, JitOptions(cache_dir=tmp_path))
    real = os.getuid()
    monkeypatch.setattr(os, "getuid", lambda: real + 1)
    with pytest.raises(CacheSecurityError, match=f"{re.escape(str(tmp_path))}.*uid {real}"):
        compile_function(F, JitOptions(cache_dir=tmp_path))


def test_world_writable_jit_folder_is_refused(tmp_path: Path) -> None:
    compile_function(F, JitOptions(cache_dir=tmp_path))
    os.chmod(tmp_path / "jit", 0o777)
    with pytest.raises(CacheSecurityError, match="jit.*chmod 700"):
        compile_function(F, JitOptions(cache_dir=tmp_path))


def test_a_source_over_the_size_limit_is_refused_before_any_compiler_runs(
    tmp_path: Path,
) -> None:
    # a limit below the few kB of F's generated C: refused with the size, nothing stored
    opts = JitOptions(cache_dir=tmp_path, max_unit_mb=1e-4)
    with pytest.raises(SourceTooLargeError, match=r"MB, over the 0\.0001 MB"):
        compile_function(F, opts)
    assert not list((tmp_path / "jit").glob("*.so"))


def _finished(job: Path, timeout_s: float = 120.0) -> bool:
    """Whether the detached worker of ``job`` ended (it deletes its job file) in time."""
    end = time.monotonic() + timeout_s
    while job.exists() and time.monotonic() < end:
        time.sleep(0.2)
    return not job.exists()


def test_the_background_worker_leaves_a_marker_for_a_source_too_large(tmp_path: Path) -> None:
    # the detached worker refuses, records why, and later builds of the same structure do
    # not queue it again
    opts = JitOptions(cache_dir=tmp_path, max_unit_mb=1e-4)
    lib = compile_in_background("big", [F], opts, key_material="big-1")
    assert lib is not None
    assert _finished(lib.with_name(lib.name + ".job"))
    marker = lib.with_name(lib.name + ".too-large")
    assert "MB, over the" in marker.read_text()
    assert not lib.exists() and not lib.with_name(lib.name + ".lock").exists()
    assert compile_in_background("big", [F], opts, key_material="big-1") is None


def test_background_compilations_queue_at_most_max_pending(tmp_path: Path) -> None:
    # distinct structures (keys): with MAX_PENDING workers queued, the next is not started
    opts = JitOptions(cache_dir=tmp_path)
    store = tmp_path / "jit"
    store.mkdir(mode=0o700)
    for i in range(MAX_PENDING):  # the locks of queued workers
        (store / f"lib{i}.so.lock").write_text("")
    assert compile_in_background("next", [F], opts, key_material="next-1") is None
    (store / "lib0.so.lock").unlink()
    started = compile_in_background("next", [F], opts, key_material="next-1")
    assert started is not None and _finished(started.with_name(started.name + ".job"))
    assert load_library("next", ["jit_cache_probe"], "next-1", opts) is not None
