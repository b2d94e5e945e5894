"""The persistent build cache (ocp.cache, ocp.nlp_cache): same solutions, refusals, races.

The NLP is the CW minimum-energy rendezvous of ``ocp_cases`` (N = 20): small enough to
build in a fraction of a second. Its solver is forced into the cache
(``LOAD_S_PER_INSTRUCTION = 0``: the store-or-not estimate is a time trade-off, not what
these tests check).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import re
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from ocp_cases import STATE_SCALE, T_TRANSFER, X0, XF, min_energy_problem

import ocp.nlp_cache as nlp_cache
from dynamics.cw import ClohessyWiltshire
from ocp.cache import ArtefactStore, CacheSecurityError, atomic_write, caching, private_dir
from ocp.multiple_shooting import MultipleShooting
from ocp.transcription import TranscribedOcp

CW = ClohessyWiltshire(n=0.0011)
J_REF = CW.min_energy_transfer(X0, XF, T_TRANSFER).cost


@pytest.fixture
def cache_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A fresh cache root for one test, NLP caching on, every solver stored."""
    root = tmp_path / "cache"
    monkeypatch.setenv("ARPO_CACHE", str(root))
    monkeypatch.setattr(nlp_cache, "LOAD_S_PER_INSTRUCTION", 0.0)
    with caching(True):
        yield root


def _build(N: int = 20, state_scale: np.ndarray = STATE_SCALE) -> TranscribedOcp:
    prob = min_energy_problem(CW, J_REF)
    prob.set_scaling(states=state_scale, controls=1e-3, cost=J_REF)
    return MultipleShooting(N=N, n_substeps=2).transcribe(prob, build="flat")


def _artefact(root: Path) -> Path:
    (art,) = [p for p in (root / "nlp").iterdir() if p.suffix == ".casadi"]
    return art


def test_cached_and_fresh_builds_give_the_same_solution(cache_dir: Path) -> None:
    fresh = _build()
    assert fresh.build_report.source == "built" and fresh.build_report.stored
    loaded = _build()
    assert loaded.build_report.loaded, loaded.build_report
    assert loaded.build_report.key == fresh.build_report.key
    a = fresh.solve({"x0": X0, "xf": XF})
    b = loaded.solve({"x0": X0, "xf": XF})
    assert a.success and b.success
    np.testing.assert_allclose(b.w_scaled, a.w_scaled, rtol=0.0, atol=1e-9)
    # the discrete minimum energy approaches the CW closed form (equations.md sec. 4)
    assert b.cost == pytest.approx(J_REF, rel=2e-2)


def test_a_parameter_change_hits_and_a_structural_change_misses(cache_dir: Path) -> None:
    first = _build()
    again = _build()
    assert again.build_report.loaded
    # a new start state is a parameter: same solver, same answer as a fresh build
    x0 = X0 + np.array([50.0, 200.0, -20.0, 0.0, 0.0, 0.0])
    with caching(False):
        reference = _build().solve({"x0": x0, "xf": XF})
    np.testing.assert_allclose(again.solve({"x0": x0, "xf": XF}).w_scaled,
                               reference.w_scaled, rtol=0.0, atol=1e-9)  # fmt: skip
    finer = _build(N=21)
    rescaled = _build(state_scale=2.0 * STATE_SCALE)  # a number baked into the graph
    for other in (finer, rescaled):
        assert other.build_report.source == "built"
        assert other.build_report.key != first.build_report.key


def test_solver_not_worth_caching_is_skipped_without_hashing_its_graph(
    cache_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(nlp_cache, "LOAD_S_PER_INSTRUCTION", 1.0)  # loading "would be slow"
    first = _build()
    assert not first.build_report.stored and "not cached" in first.build_report.note
    assert not any(p.suffix == ".casadi" for p in (cache_dir / "nlp").iterdir())

    def no_hash(*args: Any) -> str:
        raise AssertionError("the structure key was computed for a skipped NLP")

    monkeypatch.setattr(nlp_cache, "structure_key", no_hash)
    again = _build()
    assert again.build_report.source == "built"
    assert "judged at an earlier build" in again.build_report.note


def test_no_cache_switch_neither_loads_nor_stores(cache_dir: Path) -> None:
    with caching(False):
        nlp = _build()
    assert nlp.build_report.source == "built" and nlp.build_report.key is None
    assert not (cache_dir / "nlp").exists()
    off = MultipleShooting(N=20, n_substeps=2).transcribe(min_energy_problem(CW, J_REF),
                                                         cache=False, build="flat")  # fmt: skip
    assert off.build_report.note == "cache off"
    # the warm-start solver, built at the first warm solve, follows the same choice
    first = off.solve({"x0": X0, "xf": XF})
    off.solve({"x0": X0, "xf": XF}, warm_start=first)
    assert not (cache_dir / "nlp").exists()


def test_unusable_cache_location_builds_and_says_why(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("ARPO_CACHE", str(blocker / "cache"))
    with caching(True):
        nlp = _build()
    assert nlp.build_report.source == "built"
    assert nlp.build_report.note.startswith("cache unavailable")
    assert nlp.solve({"x0": X0, "xf": XF}).success


def test_truncated_artefact_is_rebuilt_not_loaded(cache_dir: Path) -> None:
    _build()
    art = _artefact(cache_dir)
    data = art.read_bytes()
    art.write_bytes(data[: len(data) // 2])
    os.chmod(art, 0o600)
    nlp = _build()
    assert nlp.build_report.source == "built"
    assert "SHA-256" in nlp.build_report.note
    assert _build().build_report.loaded  # the rebuilt copy is good
    assert nlp.solve({"x0": X0, "xf": XF}).success


def test_planted_artefact_with_loose_permissions_is_rebuilt(cache_dir: Path) -> None:
    _build()
    art = _artefact(cache_dir)
    os.chmod(art, 0o666)  # as if someone else could have written it
    nlp = _build()
    assert nlp.build_report.source == "built" and "writable" in nlp.build_report.note
    assert stat.S_IMODE(os.lstat(art).st_mode) == 0o600  # replaced by a private copy


def test_planted_artefact_owned_by_someone_else_is_rebuilt(
    cache_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _build()
    art = _artefact(cache_dir)
    real_lstat = os.lstat

    def lstat(path: Any, *a: Any, **kw: Any) -> Any:
        st = real_lstat(path, *a, **kw)
        if Path(path) == art:
            fields = list(st)
            fields[stat.ST_UID] = os.getuid() + 1
            return os.stat_result(fields)
        return st

    monkeypatch.setattr(os, "lstat", lstat)
    nlp = _build()
    assert nlp.build_report.source == "built"
    assert f"uid {os.getuid() + 1}" in nlp.build_report.note


def test_cache_folder_owned_by_another_user_is_refused(
    cache_dir: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _build()
    real = os.getuid()
    monkeypatch.setattr(os, "getuid", lambda: real + 1)
    # (as a user, the folders above the cache are "someone else's" too: either is refused)
    where = re.escape(str(cache_dir))
    with pytest.raises(CacheSecurityError, match=f"{where}.*uid {real}.*ARPO_CACHE"):
        _build()


def test_world_writable_cache_folder_is_refused(cache_dir: Path) -> None:
    private_dir("nlp")
    os.chmod(cache_dir / "nlp", 0o777)
    with pytest.raises(CacheSecurityError, match="writable by group or others.*chmod 700"):
        _build()


def test_symlink_owned_by_someone_else_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real_dir = tmp_path / "real"
    real_dir.mkdir(mode=0o700)
    link = tmp_path / "link"
    link.symlink_to(real_dir)
    monkeypatch.setenv("ARPO_CACHE", str(link))
    assert ArtefactStore("nlp").directory == link / "nlp"  # our own link is fine
    real_lstat = os.lstat

    def lstat(path: Any, *a: Any, **kw: Any) -> Any:
        st = real_lstat(path, *a, **kw)
        if Path(path) == link:
            fields = list(st)
            fields[stat.ST_UID] = os.getuid() + 1
            return os.stat_result(fields)
        return st

    monkeypatch.setattr(os, "lstat", lstat)
    with pytest.raises(CacheSecurityError, match="symbolic link owned by uid"):
        ArtefactStore("nlp")


def test_cache_inside_a_folder_others_may_write_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o777)  # no sticky bit: anyone could swap the cache folder
    monkeypatch.setenv("ARPO_CACHE", str(shared / "cache"))
    with pytest.raises(CacheSecurityError, match="shared.*lets someone else rename"):
        ArtefactStore("nlp")
    os.chmod(shared, 0o1777)  # sticky, as /tmp: accepted
    assert ArtefactStore("nlp").directory == shared / "cache" / "nlp"


def test_record_of_another_casadi_version_is_a_miss(cache_dir: Path) -> None:
    store = ArtefactStore("nlp")
    store.write("a.bin", "k", b"payload", {"plugin": "ipopt"})
    assert store.read("a.bin", "k", {"plugin": "ipopt"}) == (b"payload", "")
    rec = store.path("a.bin.json")
    atomic_write(rec, rec.read_bytes().replace(b'"casadi_version": "', b'"casadi_version": "0.'))
    data, why = store.read("a.bin", "k", {"plugin": "ipopt"})
    assert data is None and "casadi_version" in why
    assert store.read("a.bin", "k", {"plugin": "fatrop"})[0] is None


# ---------------------------------------------------------------------- concurrency
def _build_and_solve(root: str) -> tuple[str, float]:
    os.environ["ARPO_CACHE"] = root
    nlp_cache.LOAD_S_PER_INSTRUCTION = 0.0
    with caching(True):
        nlp = _build()
    return nlp.build_report.source, nlp.solve({"x0": X0, "xf": XF}).cost


def _writer(root: str, fill: int, rounds: int) -> None:
    os.environ["ARPO_CACHE"] = root
    store = ArtefactStore("race")
    for _ in range(rounds):
        store.write("blob", "k", bytes([fill]) * 2_000_000, {})


@pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="needs fork")
def test_concurrent_builds_both_succeed(cache_dir: Path) -> None:
    ctx = mp.get_context("fork")
    with ctx.Pool(2) as pool:
        out = pool.map(_build_and_solve, [str(cache_dir)] * 2)
    costs = [c for _, c in out]
    assert costs[0] == pytest.approx(costs[1], rel=1e-9)
    assert _build().build_report.loaded


@pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="needs fork")
def test_concurrent_writers_never_expose_a_partial_file(cache_dir: Path) -> None:
    ctx = mp.get_context("fork")
    procs = [ctx.Process(target=_writer, args=(str(cache_dir), fill, 15)) for fill in (1, 2)]
    for p in procs:
        p.start()
    store = ArtefactStore("race")
    whole = {bytes([f]) * 2_000_000 for f in (1, 2)}
    seen = 0
    while any(p.is_alive() for p in procs):
        data, _ = store.read("blob", "k", {})
        if data is not None:
            assert data in whole
            seen += 1
    for p in procs:
        p.join()
        assert p.exitcode == 0
    data, _ = store.read("blob", "k", {})
    assert data in whole or data is None
