"""Compile a CasADi Function to a shared library once, cached by a hash of its C code.

CasADi's ``jit`` option recompiles on every build. For the NMPC only the per-stage
functions are compiled (one stage, mapped over the horizon: the build time does not grow
with ``N``, see the project's performance notes), and the library is cached under a file
name that is the SHA-256 of the generated C source and of the compiler flags, so a second
build of the same problem loads it in milliseconds. Any change of the model, the
weights' layout or the constraints changes the source and therefore the hash.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from ocp.errors import OcpDefinitionError

#: Default cache directory (``$ARPO_JIT_CACHE`` overrides it).
DEFAULT_CACHE = Path(os.environ.get("ARPO_JIT_CACHE", Path(tempfile.gettempdir()) / "arpo_jit"))


@dataclass(frozen=True)
class JitOptions:
    """How to compile.

    Attributes:
        cache_dir: where compiled libraries are kept (created if missing).
        compiler: C compiler executable.
        flags: compiler flags (``-O2`` builds quickly; ``-O3`` gains little here).
    """

    cache_dir: Path = DEFAULT_CACHE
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
    """Generate C code for ``fn``, compile it (unless cached) and load it.

    Raises:
        OcpDefinitionError: no compiler, or compilation failed (the compiler's message).
    """
    opts = options or JitOptions()
    t0 = time.perf_counter()
    if shutil.which(opts.compiler) is None:
        raise OcpDefinitionError(
            f"JIT needs a C compiler: {opts.compiler!r} was not found on PATH; install one "
            "(e.g. apt-get install gcc) or build the NMPC with jit=False"
        )
    name = fn.name()
    cg = ca.CodeGenerator(name, {"with_header": False, "casadi_real": "double"})
    cg.add(fn)
    src = cg.dump()
    key = hashlib.sha256((src + "\0" + opts.compiler + " ".join(opts.flags)).encode()).hexdigest()
    cache = Path(opts.cache_dir)
    cache.mkdir(parents=True, exist_ok=True)
    lib = cache / f"{name}_{key[:24]}.so"
    cached = lib.exists()
    if not cached:
        with tempfile.TemporaryDirectory(dir=cache) as tmp:
            c_file = Path(tmp) / f"{name}.c"
            c_file.write_text(src)
            out = Path(tmp) / lib.name
            cmd = [opts.compiler, *opts.flags, "-fPIC", "-shared", str(c_file), "-o", str(out),
                   "-lm"]  # fmt: skip
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if proc.returncode != 0:
                raise OcpDefinitionError(
                    f"compiling {name} failed ({' '.join(cmd)}): {proc.stderr.strip()[-500:]}"
                )
            os.replace(out, lib)  # atomic: a concurrent build never loads a partial file
    loaded = ca.external(name, str(lib))
    return CompiledFunction(loaded, lib, cached, time.perf_counter() - t0)


__all__ = ["DEFAULT_CACHE", "CompiledFunction", "JitOptions", "compile_function"]
