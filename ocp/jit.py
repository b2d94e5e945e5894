"""Compile CasADi Functions to a shared library once, cached by a hash of their C code.

CasADi's ``jit`` option recompiles on every build. The engine compiles only per-stage
functions (one stage, mapped over the horizon: the build time does not grow with ``N``;
:mod:`ocp.assembly`), and the library is cached under a file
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
import importlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import casadi as ca

from ocp.cache import ArtefactStore, atomic_write, cache_root, check_private_dir, untrusted_reason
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
        max_unit_mb: a library one of whose Functions generates more C than this [MB] is
            not compiled (:class:`SourceTooLargeError`; its callers stay interpreted).
            Measured with gcc 12 on 2 cores: the docking stage Hessian (4.4 MB of C)
            compiles at ``-O1`` in about a minute; the VSCMG docking stage Hessian
            (32.7 MB) ran over 50 min and 4.7 GB at ``-O1`` and took 4 min and 5.4 GB at
            ``-O0``.
    """

    cache_dir: Path | None = None
    compiler: str = "gcc"
    flags: tuple[str, ...] = ("-O2",)
    max_unit_mb: float = 16.0


class SourceTooLargeError(OcpDefinitionError):
    """The generated C of a Function exceeds :attr:`JitOptions.max_unit_mb`."""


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
    lib = compile_library(fn.name(), [fn], options)
    return CompiledFunction(lib.functions[0], lib.library, lib.cached, lib.build_time_s)


@dataclass(frozen=True)
class CompiledLibrary:
    """Several Functions compiled into one shared library (see :func:`compile_library`).

    Attributes:
        functions: the loaded ``casadi.external`` Functions, in the order given.
        library: path of the shared library.
        cached: whether it was loaded from the cache (no compilation).
        build_time_s: code generation + compilation (or loading) time [s].
    """

    functions: tuple[ca.Function, ...]
    library: Path
    cached: bool
    build_time_s: float


def compiler_available(options: JitOptions | None = None) -> bool:
    """Whether the C compiler of ``options`` is on ``PATH``."""
    return shutil.which((options or JitOptions()).compiler) is not None


def _library_name(name: str, fns: Sequence[ca.Function], opts: JitOptions,
                  key_material: str | None) -> tuple[str, str]:
    """``(file name, key)``: the key hashes the C source, or ``key_material`` when given."""
    if key_material is None:
        material = "src\0" + "".join(_source(fn) for fn in fns)
    else:
        material = "key\0" + key_material
    return _name_and_key(name, opts, material)


def _name_and_key(name: str, opts: JitOptions, material: str) -> tuple[str, str]:
    key = hashlib.sha256((material + "\0" + opts.compiler + " ".join(opts.flags)).encode())
    digest = key.hexdigest()
    return f"{name}_{digest[:24]}.so", digest


def _source(fn: ca.Function) -> str:
    cg = ca.CodeGenerator(fn.name(), {"with_header": False, "casadi_real": "double"})
    cg.add(fn)
    return str(cg.dump())


def _made_with(opts: JitOptions, compiler: str) -> dict[str, object]:
    return {"compiler": opts.compiler, "compiler_path": compiler, "flags": list(opts.flags)}


def load_library(
    name: str, function_names: Sequence[str], key_material: str,
    options: JitOptions | None = None,
) -> CompiledLibrary | None:
    """The cached library that :func:`compile_library` made with this ``key_material``
    (its Functions loaded by name), or ``None`` when it is not cached or not trusted.

    Generates no code: the cheap path of a build whose library exists.
    """
    opts = options or JitOptions()
    t0 = time.perf_counter()
    compiler = shutil.which(opts.compiler)
    if compiler is None:
        return None
    lib_name, key = _name_and_key(name, opts, "key\0" + key_material)
    store = ArtefactStore("jit", root=opts.cache_dir)
    lib, _ = store.verified_path(lib_name, key, _made_with(opts, compiler))
    if lib is None:
        return None
    loaded = tuple(ca.external(n, str(lib)) for n in function_names)
    return CompiledLibrary(loaded, lib, True, time.perf_counter() - t0)


def compile_library(
    name: str,
    fns: Sequence[ca.Function],
    options: JitOptions | None = None,
    *,
    key_material: str | None = None,
    jobs: int | None = None,
) -> CompiledLibrary:
    """Generate C code for ``fns`` into one library ``name``, compile it once, load it.

    The library's file name carries the SHA-256 of the generated source (or of
    ``key_material``: a cheaper string that determines the source, e.g. the serialised
    Functions the others are derived from), the compiler and its flags: a structural
    change gives another library, a second build of the same Functions loads the cached
    copy in milliseconds without generating any code. Each Function is compiled as its
    own translation unit, several at a time (one per core), then linked.

    Args:
        jobs: compilers run at once (default: one per core).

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
            "(e.g. apt-get install gcc) or build without compilation (jit=False, "
            "build='stages')"
        )
    lib_name, key = _library_name(name, fns, opts, key_material)
    store = ArtefactStore("jit", root=opts.cache_dir)
    made_with = _made_with(opts, compiler)
    lib, _ = store.verified_path(lib_name, key, made_with)
    cached = lib is not None
    if lib is None:
        with tempfile.TemporaryDirectory(dir=store.directory) as tmp:
            out = Path(tmp) / lib_name
            units = [(Path(tmp) / f"{fn.name()}.c", _source(fn)) for fn in fns]
            _check_sizes(name, units, opts)
            _build(opts, units, out, jobs or max(1, os.cpu_count() or 1))
            lib = store.write_file(lib_name, key, out, made_with)
    loaded = tuple(ca.external(fn.name(), str(lib)) for fn in fns)
    return CompiledLibrary(loaded, lib, cached, time.perf_counter() - t0)


def compile_c_source(
    name: str, source: str, options: JitOptions | None = None, *, key_material: str = ""
) -> Path:
    """Compile one hand-written C ``source`` into the private store (once; cached by the
    SHA-256 of the source, ``key_material``, the compiler and its flags) and return the
    library's path, for ``ctypes``. Same trust rules as :func:`compile_library`.

    Raises:
        OcpDefinitionError: no compiler, or compilation failed (the compiler's message).
        ocp.cache.CacheSecurityError: the cache folder is not private to this user.
    """
    opts = options or JitOptions()
    compiler = shutil.which(opts.compiler)
    if compiler is None:
        raise OcpDefinitionError(
            f"compiling {name} needs a C compiler: {opts.compiler!r} was not found on PATH; "
            "install one (e.g. apt-get install gcc)"
        )
    lib_name, key = _name_and_key(name, opts, "csrc\0" + source + "\0" + key_material)
    store = ArtefactStore("jit", root=opts.cache_dir)
    made_with = _made_with(opts, compiler)
    lib, _ = store.verified_path(lib_name, key, made_with)
    if lib is None:
        with tempfile.TemporaryDirectory(dir=store.directory) as tmp:
            out = Path(tmp) / lib_name
            _build(opts, [(Path(tmp) / f"{name}.c", source)], out, 1)
            lib = store.write_file(lib_name, key, out, made_with)
    return lib


def _check_sizes(name: str, units: list[tuple[Path, str]], opts: JitOptions) -> None:
    """Refuse a library with a unit over ``opts.max_unit_mb`` (before any compiler runs)."""
    big = max(units, key=lambda u: len(u[1]))
    mb = len(big[1]) / 1e6
    if mb > opts.max_unit_mb:
        raise SourceTooLargeError(
            f"{name}: the generated C of {big[0].stem} is {mb:.1f} MB, over the "
            f"{opts.max_unit_mb:g} MB a compilation is allowed (JitOptions.max_unit_mb; gcc "
            "needs tens of minutes and several GB for such a file); its Functions stay "
            "interpreted (build='stages'), or raise max_unit_mb to compile it anyway"
        )


def _build(opts: JitOptions, units: list[tuple[Path, str]], out: Path, jobs: int) -> None:
    """Compile the C units (``jobs`` at a time) and link them into ``out``."""
    objects: list[Path] = []
    running: list[tuple[subprocess.Popen[str], list[str]]] = []

    def reap(proc: subprocess.Popen[str], cmd: list[str]) -> None:
        _, err = proc.communicate()
        if proc.returncode != 0:
            raise OcpDefinitionError(f"compiling failed ({' '.join(cmd)}): {err.strip()[-500:]}")

    try:
        for c_file, src in units:
            c_file.write_text(src)
            obj = c_file.with_suffix(".o")
            cmd = [opts.compiler, *opts.flags, "-fPIC", "-c", str(c_file), "-o", str(obj)]
            if len(running) >= jobs:
                reap(*running.pop(0))
            running.append((subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True), cmd))
            objects.append(obj)
        while running:
            reap(*running.pop(0))
    finally:
        for left, _ in running:
            left.kill()
            left.wait()
    cmd = [opts.compiler, "-shared", *map(str, objects), "-o", str(out), "-lm"]
    linked = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if linked.returncode != 0:
        raise OcpDefinitionError(
            f"linking failed ({' '.join(cmd)}): {linked.stderr.strip()[-500:]}"
        )


def compile_in_background(
    name: str,
    fns: Sequence[ca.Function],
    options: JitOptions | None = None,
    *,
    key_material: str | None = None,
    builder: str | None = None,
) -> Path | None:
    """Start compiling the library of :func:`compile_library` in a detached process.

    ``builder`` (``"module:function"``, optional) derives the Functions to compile from
    ``fns`` in the worker, as ``function(fns)``: the caller then serialises
    only the few Functions the others are derived from (derivatives are made there).
    ``key_material`` must then be given (the library cannot be named by its source).

    The calling program goes on with interpreted Functions and ends whenever it likes;
    the next build of the same Functions finds the library in the cache. One compilation
    per library at a time: a lock file (``<library>.lock`` in the store, younger than
    :data:`LOCK_TIMEOUT_S`) makes concurrent callers (campaign workers) skip. The worker's
    compiler messages go to ``<library>.log`` in the store.

    Returns:
        the library's path when a compilation was started, ``None`` when it is cached
        already, another one is under way, or no compiler exists.
    """
    opts = options or JitOptions()
    compiler = shutil.which(opts.compiler)
    if compiler is None:
        return None
    if builder is not None and key_material is None:
        raise OcpDefinitionError("compile_in_background: a builder needs key_material")
    lib_name, key = _library_name(name, fns, opts, key_material)
    store = ArtefactStore("jit", root=opts.cache_dir)
    if store.verified_path(lib_name, key, _made_with(opts, compiler))[0] is not None:
        return None
    if store.path(lib_name + TOO_LARGE).exists() or _pending(store) >= MAX_PENDING:
        return None
    lock = store.path(lib_name + ".lock")
    try:
        if time.time() - lock.stat().st_mtime < LOCK_TIMEOUT_S:
            return None
        lock.unlink()
    except FileNotFoundError:
        pass
    try:
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600)
    except FileExistsError:
        return None
    os.close(fd)
    job = {"name": name, "functions": [fn.serialize() for fn in fns],
           "compiler": opts.compiler, "flags": list(opts.flags),
           "max_unit_mb": opts.max_unit_mb,
           "cache_dir": str(opts.cache_dir) if opts.cache_dir else None,
           "key_material": key_material, "lock": str(lock), "builder": builder}  # fmt: skip
    job_file = store.path(lib_name + ".job")
    atomic_write(job_file, json.dumps(job).encode("utf-8"))
    log = open(store.path(lib_name + ".log"), "w")  # noqa: SIM115 (handed to the child)
    try:
        subprocess.Popen([sys.executable, "-c", _WORKER, str(job_file)], stdout=log,
                         stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                         start_new_session=True, env=dict(os.environ))  # fmt: skip
    finally:
        log.close()
    return store.path(lib_name)


_WORKER = "import sys; from ocp.jit import _run_job; raise SystemExit(_run_job(sys.argv[1]))"
#: A compilation lock older than this [s] is taken to belong to a dead worker.
LOCK_TIMEOUT_S = 1800.0
#: Background compilations queued at once at most (each waits its turn as a process of
#: ~75 MB): a campaign whose runs each have another structure (numbers baked into a
#: Function, e.g. dispersed inertias) would otherwise queue one per run.
MAX_PENDING = 2
#: The file whose ``flock`` background workers take turns on.
TURN_LOCK = "background.lock"
#: Suffix of the marker a worker leaves for a library it refused as too large, so that
#: later builds of the same structure do not start it again.
TOO_LARGE = ".too-large"


def _pending(store: ArtefactStore) -> int:
    """Background compilations queued or running in ``store`` (live lock files)."""
    now = time.time()
    count = 0
    for lock in store.directory.glob("*.lock"):
        if lock.name == TURN_LOCK:
            continue
        try:
            count += now - lock.stat().st_mtime < LOCK_TIMEOUT_S
        except FileNotFoundError:
            pass
    return count


def _run_job(job_file: str) -> int:
    """The detached worker of :func:`compile_in_background`.

    It runs at the lowest CPU priority, one compiler at a time, and background workers
    take turns (an exclusive ``flock`` on ``background.lock`` in the store), so the
    program that started them keeps the other cores.
    """
    import fcntl

    path = Path(job_file)
    check_private_dir(path.parent)  # the job holds Functions to deserialise: trust the store
    why = untrusted_reason(path)
    if why is not None:
        print(f"refusing {path}: {why}", flush=True)
        return 2
    job = json.loads(path.read_text(encoding="utf-8"))
    try:
        os.nice(19)
        with open(path.parent / TURN_LOCK, "a") as turn:
            fcntl.flock(turn, fcntl.LOCK_EX)
            fns = [ca.Function.deserialize(s) for s in job["functions"]]
            if job.get("builder"):
                module, func = job["builder"].split(":")
                fns = getattr(importlib.import_module(module), func)(fns)
            opts = JitOptions(cache_dir=Path(job["cache_dir"]) if job["cache_dir"] else None,
                              compiler=job["compiler"], flags=tuple(job["flags"]),
                              max_unit_mb=float(job.get("max_unit_mb", 16.0)))  # fmt: skip
            try:
                lib = compile_library(job["name"], fns, opts, key_material=job["key_material"],
                                      jobs=1)  # fmt: skip
            except SourceTooLargeError as err:
                marker = Path(job["lock"]).with_suffix(TOO_LARGE)
                atomic_write(marker, str(err).encode("utf-8"))
                print(f"not compiled: {err}", flush=True)
                return 3
        print(f"compiled {lib.library.name} in {lib.build_time_s:.1f} s", flush=True)
        return 0
    finally:
        path.unlink(missing_ok=True)
        Path(job["lock"]).unlink(missing_ok=True)


__all__ = [
    "CompiledFunction",
    "CompiledLibrary",
    "JitOptions",
    "LOCK_TIMEOUT_S",
    "MAX_PENDING",
    "SourceTooLargeError",
    "compile_function",
    "compile_in_background",
    "compile_c_source",
    "compile_library",
    "compiler_available",
    "load_library",
    "default_cache_dir",
]

