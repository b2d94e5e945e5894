"""The persistent NLP-solver cache: a solver built once per NLP structure, loaded afterwards.

:func:`cached_nlpsol` is ``casadi.nlpsol`` through the private store of :mod:`ocp.cache`
(``<cache>/nlp``). The key (:func:`structure_key`) is the SHA-256 of the serialised NLP
``(w, p) -> (f, g)`` (its whole symbolic graph: grid, constraint groups, scaling and every
number written into the graph), of the solver name, plugin and options, and of the toolkit
and CasADi versions. Numbers that are NLP parameters (``p``) or bounds (``lbx``, ``ubx``,
``lbg``, ``ubg``: passed at each solve) are not in the graph, so changing them hits the
cache; any structural change, or a number baked into the graph, misses it.

The artefact is the solver Function serialised with its derivative functions
(``Function.serialize``), loaded with ``Function.deserialize`` after the checks of
:class:`ocp.cache.ArtefactStore`. Loading is not free: with CasADi 3.8 deserialising an SX
Function costs about :data:`LOAD_S_PER_INSTRUCTION` per instruction, roughly twice what
``nlpsol`` spends generating it. A hit saves only the ``nlpsol`` call (the NLP graph is
built in Python either way: the key hashes it, and the transcription evaluates it), so a
solver is stored only when its estimated load time is below :data:`STORE_IF_LOAD_BELOW`
of that call, i.e. for NLPs whose solver set-up costs more than their instruction count
suggests; the :class:`BuildReport` says which (``benchmarks/bench_build_cache.py``
measures both sides). Solvers built with CasADi's ``jit`` option are never cached.

Computing the key serialises the NLP graph (about 0.4 s for the docking NLP). When a solver
is judged not worth storing, a small "skip" artefact is stored instead under a cheap
pre-key (:func:`size_key`: name, plugin, options, versions and the NLP's sizes and
instruction count), so the next build of that structure goes straight to ``nlpsol``.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca

from ocp.cache import (
    CASADI_VERSION,
    TOOLKIT_VERSION,
    ArtefactStore,
    CacheSecurityError,
    cache_enabled,
)

#: Deserialisation cost per SX instruction [s], measured with CasADi 3.8.2 on a 2-core
#: x86-64 machine (2.5-2.9 us for NLPs of 7e4 to 1e7 derivative instructions).
LOAD_S_PER_INSTRUCTION = 3e-6
#: Store a solver only if its estimated load time is below this fraction of its build time.
STORE_IF_LOAD_BELOW = 0.5


@dataclass(frozen=True)
class BuildReport:
    """How one NLP solver was obtained.

    Attributes:
        name: the solver's name.
        source: ``'built'`` (``casadi.nlpsol``) or ``'cache'`` (loaded).
        seconds: time to build or load it, the structure key included [s].
        key: the structure key (``None`` when the cache was off).
        stored: whether a build was written to the cache.
        note: why it was not cached or loaded (empty otherwise).
    """

    name: str
    source: str
    seconds: float
    key: str | None
    stored: bool
    note: str

    @property
    def loaded(self) -> bool:
        """Whether the solver came from the cache."""
        return self.source == "cache"

    def describe(self) -> str:
        """E.g. ``loaded from cache in 0.2 s`` or ``built in 9.8 s, not cached: ...``."""
        if self.loaded:
            return f"loaded from cache in {self.seconds:.1f} s" + (
                f" ({self.note})" if self.note else "")
        return f"built in {self.seconds:.1f} s" + (f", {self.note}" if self.note else "")

    def as_dict(self) -> dict[str, Any]:
        """JSON-able form (for manifests)."""
        return {"name": self.name, "source": self.source, "seconds": self.seconds,
                "key": self.key, "stored": self.stored, "note": self.note}  # fmt: skip


def structure_key(
    name: str, plugin: str, nlp: Mapping[str, Any], options: Mapping[str, Any]
) -> str:
    """SHA-256 (hex) of the NLP graph, the solver's name, plugin, options and the versions."""
    fn = ca.Function("nlp_structure", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    h = hashlib.sha256(fn.serialize().encode())
    context = {"name": name, "plugin": plugin, "options": options,
               "toolkit": TOOLKIT_VERSION, "casadi": CASADI_VERSION}  # fmt: skip
    h.update(json.dumps(context, sort_keys=True, default=repr).encode())
    return h.hexdigest()


def size_key(
    name: str, plugin: str, nlp: Mapping[str, Any], options: Mapping[str, Any]
) -> str:
    """SHA-256 (hex) of what :func:`structure_key` hashes, with the NLP graph replaced by
    its sizes and instruction count (cheap; used only to skip NLPs not worth caching)."""
    fn = ca.Function("nlp_structure", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]])
    context = {"name": name, "plugin": plugin, "options": options,
               "toolkit": TOOLKIT_VERSION, "casadi": CASADI_VERSION,
               "sizes": [fn.nnz_in(0), fn.nnz_in(1), fn.nnz_out(1)],
               "instructions": int(fn.n_instructions()), "nodes": int(fn.n_nodes())}  # fmt: skip
    return hashlib.sha256(json.dumps(context, sort_keys=True, default=repr).encode()).hexdigest()


def derivative_instructions(solver: ca.Function) -> int:
    """Instructions of the solver's own functions (NLP, gradient, Jacobian, Hessian)."""
    total = 0
    for sub in solver.get_function():
        total += int(solver.get_function(sub).n_instructions())
    return total


def cached_nlpsol(
    name: str,
    plugin: str,
    nlp: Mapping[str, Any],
    options: Mapping[str, Any],
    *,
    enabled: bool | None = None,
) -> tuple[ca.Function, BuildReport]:
    """``casadi.nlpsol(name, plugin, nlp, options)`` through the build cache.

    Args:
        enabled: use the cache (default :func:`ocp.cache.cache_enabled`).

    Raises:
        RuntimeError: from ``casadi.nlpsol`` (bad options ...), unchanged.
        ocp.cache.CacheSecurityError: the cache folder is not private to this user. Any
            other failure of the cache (no folder can be made, a full disk) only skips it,
            with the reason in the report's note.
    """
    t0 = time.perf_counter()
    use = cache_enabled() if enabled is None else bool(enabled)
    opts = dict(options)
    if not use or opts.get("jit"):
        solver = ca.nlpsol(name, plugin, dict(nlp), opts)
        note = "cache off" if not use else "not cached: jit-compiled"
        return solver, BuildReport(name, "built", time.perf_counter() - t0, None, False, note)
    try:
        store = ArtefactStore("nlp")
    except CacheSecurityError:
        raise
    except OSError as exc:  # e.g. a read-only home: build, say why nothing was cached
        solver = ca.nlpsol(name, plugin, dict(nlp), opts)
        note = f"cache unavailable: {exc}"
        return solver, BuildReport(name, "built", time.perf_counter() - t0, None, False, note)
    pre = size_key(name, plugin, nlp, opts)
    skip_file = f"{name}_{pre[:32]}.skip"
    skip, _ = store.read(skip_file, pre, {"plugin": plugin})
    if skip is not None:
        solver = ca.nlpsol(name, plugin, dict(nlp), opts)
        why = json.loads(skip.decode("utf-8")).get("note", "not cached")
        note = f"{why} (judged at an earlier build)"
        return solver, BuildReport(name, "built", time.perf_counter() - t0, None, False, note)
    key = structure_key(name, plugin, nlp, opts)
    file = f"{name}_{key[:32]}.casadi"
    made_with = {"plugin": plugin}
    data, why = store.read(file, key, made_with)
    if data is not None:
        try:
            solver = ca.Function.deserialize(data.decode("utf-8"))
        except (RuntimeError, UnicodeDecodeError) as exc:
            why = f"{file}: does not deserialise ({str(exc).strip().splitlines()[-1][:80]})"
        else:
            return solver, BuildReport(name, "cache", time.perf_counter() - t0, key, False, "")
    solver = ca.nlpsol(name, plugin, dict(nlp), opts)
    build_s = time.perf_counter() - t0
    n_instr = derivative_instructions(solver)
    load_s = n_instr * LOAD_S_PER_INSTRUCTION
    if load_s < STORE_IF_LOAD_BELOW * build_s:
        failed = _write(store, file, key, solver.serialize().encode("utf-8"), made_with)
        note = "cached" if why.endswith("absent") else f"cached; previous copy refused: {why}"
        note = failed or note
        return solver, BuildReport(name, "built", time.perf_counter() - t0, key, not failed, note)
    note = (f"not cached: loading its {n_instr / 1e6:.1f} M instructions would take "
            f"~{load_s:.2g} s, more than half of building them")  # fmt: skip
    _write(store, skip_file, pre, json.dumps({"note": note}).encode("utf-8"), {"plugin": plugin})
    return solver, BuildReport(name, "built", build_s, key, False, note)


def _write(
    store: ArtefactStore, name: str, key: str, data: bytes, made_with: dict[str, Any]
) -> str:
    """Store an artefact; ``''`` on success, else why not (a full disk must not fail a build)."""
    try:
        store.write(name, key, data, made_with)
    except CacheSecurityError:
        raise
    except OSError as exc:
        return f"not cached: writing {store.path(name)} failed ({exc})"
    return ""


__all__ = [
    "LOAD_S_PER_INSTRUCTION",
    "STORE_IF_LOAD_BELOW",
    "BuildReport",
    "cached_nlpsol",
    "derivative_instructions",
    "size_key",
    "structure_key",
]
