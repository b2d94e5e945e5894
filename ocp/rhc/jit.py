"""Compile a CasADi Function to a shared library once, cached by a hash of its C code.

CasADi's ``jit`` option recompiles on every build. For the NMPC only the per-stage
functions are compiled (one stage, mapped over the horizon: the build time does not grow
with ``N``, see the project's performance notes), and the library is cached under a file
name that is the SHA-256 of the generated C source and of the compiler and its flags, so a
second build of the same problem loads it in milliseconds. Any change of the model, the
weights' layout or the constraints changes the source and therefore the hash.

The libraries live in the private per-user store of :mod:`ocp.cache` (``<cache>/jit``,
mode 0700), each with a record (toolkit and CasADi versions, compiler, flags, SHA-256 of
the library). A library is loaded only if the folder and the file are the user's own and
private and its bytes match the record; anything else (planted, truncated, compiled with
other flags) is recompiled and replaced. Compilation happens in a private temporary
folder inside the store and the library is moved into place with ``os.replace``, so a
concurrent build never loads a partial file.
"""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from ocp.cache import ArtefactStore, cache_root
from ocp.errors import OcpDefinitionError


def default_cache_dir() -> Path:
    """The cache root of :func:`ocp.cache.cache_root` (``$ARPO_CACHE`` moves it)."""
    return cache_root()


@dataclass(frozen=True)
class JitOptions:
    """How to compile.

    Attributes:
        cache_dir: the cache root (libraries go to its private ``jit`` folder); ``None``:
            :func:`ocp.cache.cache_root`, read when compiling.
        compiler: C compiler executable.
        flags: compiler flags (``-O2`` builds quickly; ``-O3`` gains little here).
    """

    cache_dir: Path | None = None
    compiler: str = "gcc"
    flags: tuple[str, ...] = ("-O2",)


@dataclass(frozen=True)
class CompiledFunction:
    """A compiled function and how it was obtained.

    Attributes:
        function: the loaded ``casadi.external`` (same inputs/outputs as the original).
        library: path of the shared library.
        cached: whether it was loaded from the cache (no compilation).
        build_time_s: code generation + compilation (or loading) time [s].
    """

    function: ca.Function
    library: Path
    cached: bool
    build_time_s: float


def compile_function(fn: ca.Function, options: JitOptions | None = None) -> CompiledFunction:
    """Generate C code for ``fn``, compile it (unless a trusted copy is cached) and load it.

    Raises:
        OcpDefinitionError: no compiler, or compilation failed (the compiler's message).
        ocp.cache.CacheSecurityError: the cache folder is not private to this user.
    """
    opts = options or JitOptions()
    t0 = time.perf_counter()
    compiler = shutil.which(opts.compiler)
    if compiler is None:
        raise OcpDefinitionError(
            f"JIT needs a C compiler: {opts.compiler!r} was not found on PATH; install one "
            "(e.g. apt-get install gcc) or build the NMPC with jit=False"
        )
    name = fn.name()
    cg = ca.CodeGenerator(name, {"with_header": False, "casadi_real": "double"})
    cg.add(fn)
    src = cg.dump()
    key = hashlib.sha256((src + "\0" + opts.compiler + " ".join(opts.flags)).encode()).hexdigest()
    store = ArtefactStore("jit", root=opts.cache_dir)
    lib_name = f"{name}_{key[:24]}.so"
    made_with = {"compiler": opts.compiler, "compiler_path": compiler, "flags": list(opts.flags)}
    lib, _ = store.verified_path(lib_name, key, made_with)
    cached = lib is not None
    if lib is None:
        with tempfile.TemporaryDirectory(dir=store.directory) as tmp:
            c_file = Path(tmp) / f"{name}.c"
            c_file.write_text(src)
            out = Path(tmp) / lib_name
            cmd = [opts.compiler, *opts.flags, "-fPIC", "-shared", str(c_file), "-o", str(out),
                   "-lm"]  # fmt: skip
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if proc.returncode != 0:
                raise OcpDefinitionError(
                    f"compiling {name} failed ({' '.join(cmd)}): {proc.stderr.strip()[-500:]}"
                )
            lib = store.write_file(lib_name, key, out, made_with)
    loaded = ca.external(name, str(lib))
    return CompiledFunction(loaded, lib, cached, time.perf_counter() - t0)


__all__ = ["CompiledFunction", "JitOptions", "compile_function", "default_cache_dir"]
