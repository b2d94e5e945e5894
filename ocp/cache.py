"""A private, per-user store of build artefacts (serialised NLP solvers, compiled libraries).

Loading a build artefact executes it (a CasADi Function runs its instructions, a shared
library runs native code), so the store trusts a file only if nobody but the current user
could have written it:

- The root is :func:`cache_root`: ``$ARPO_CACHE`` if set, else the platform's per-user
  cache folder (``$XDG_CACHE_HOME/arpo`` or ``~/.cache/arpo`` on Linux,
  ``~/Library/Caches/arpo`` on macOS, ``%LOCALAPPDATA%/arpo/Cache`` on Windows). The root
  and its sub-folders are created with mode 0700.
- Before anything is read, every folder from the root down is checked
  (:func:`check_private_dir`): owned by the current user, not writable by group or
  others, no component of the path is a symbolic link owned by another user (root's
  are accepted), and no folder above it lets another user rename its entries. A folder
  that fails raises :class:`CacheSecurityError`, one line naming the path and the fix.
- Every artefact ``A`` has a record ``A.json`` (:class:`ArtefactRecord`): what it is, its
  key, the toolkit and CasADi versions, how it was made (compiler and flags for compiled
  code) and the SHA-256 and size of its bytes. A file that is not a regular file owned by
  the user and private, whose record is missing or does not match, or whose bytes do not
  hash to the record (truncated, corrupt, half-replaced) is a miss: the caller rebuilds it
  and the new artefact replaces it. Such a file is never loaded.
- Writes are atomic (a temporary file in the same folder, then ``os.replace``; payload
  first, record second), so a concurrent reader sees the old pair, the new pair, or a
  mismatch (a miss), never a partial file.

The store does not decide WHAT is worth caching; :mod:`ocp.nlp_cache` (NLP solvers) and
:mod:`ocp.jit` (compiled stage functions) do.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import stat
import sys
import tempfile
from collections.abc import Iterator, Mapping
from contextvars import ContextVar
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca

from dynamics import __version__ as TOOLKIT_VERSION
from dynamics.errors import ArpoError

#: The CasADi version artefacts are made with (part of every record and key).
CASADI_VERSION: str = ca.CasadiMeta.version()

#: Format of the records; a record of another format is a miss.
RECORD_FORMAT = 1

#: Whether build caches are used (``$ARPO_NO_CACHE`` set to a non-empty value turns them
#: off for the process; :func:`caching` for a block).
_ENABLED: ContextVar[bool | None] = ContextVar("arpo_cache_enabled", default=None)


class CacheSecurityError(ArpoError, PermissionError):
    """The build cache folder could be written by someone else, so nothing in it is loaded."""


def cache_root() -> Path:
    """The per-user cache folder (module docstring); read from the environment at each call."""
    env = os.environ.get("ARPO_CACHE")
    if env:
        return Path(env).expanduser().absolute()
    home = Path.home()
    if sys.platform == "darwin":
        return home / "Library" / "Caches" / "arpo"
    if os.name == "nt":
        base = os.environ.get("LOCALAPPDATA")
        return (Path(base) if base else home / "AppData" / "Local") / "arpo" / "Cache"
    xdg = os.environ.get("XDG_CACHE_HOME")
    base_dir = Path(xdg) if xdg and Path(xdg).is_absolute() else home / ".cache"
    return base_dir / "arpo"


def cache_enabled() -> bool:
    """Whether build caches are on here (:func:`caching` block, else ``$ARPO_NO_CACHE``)."""
    flag = _ENABLED.get()
    if flag is not None:
        return flag
    return not os.environ.get("ARPO_NO_CACHE")


@contextlib.contextmanager
def caching(enabled: bool) -> Iterator[None]:
    """Turn the build caches on or off inside a ``with`` block (the API switch)."""
    token = _ENABLED.set(bool(enabled))
    try:
        yield
    finally:
        _ENABLED.reset(token)


def _uid() -> int | None:
    return os.getuid() if hasattr(os, "getuid") else None


def _fix_hint(path: Path) -> str:
    return (
        f"remove it (rm -rf '{path}') or set ARPO_CACHE to a folder only you can write, "
        "or run without the cache (--no-cache)"
    )


def check_private_dir(path: Path) -> None:
    """Raise :class:`CacheSecurityError` unless ``path`` is a folder only this user can write.

    Checks (POSIX only): no component of ``path`` is a symbolic link owned by another user
    than this one or root; every folder above it belongs to this user or root and, if
    group or others may write it, has the sticky bit (as ``/tmp``), so nobody else can
    rename the cache away and put theirs in its place; the folder itself exists, is owned
    by this user and is not writable by group or others.
    """
    uid = _uid()
    path = Path(path).absolute()
    for comp in [path, *path.parents]:
        try:
            st = os.lstat(comp)
        except FileNotFoundError:
            continue
        if uid is None:
            continue
        if stat.S_ISLNK(st.st_mode) and st.st_uid not in (uid, 0):
            raise CacheSecurityError(
                f"build cache {path} is not safe: {comp} is a symbolic link owned by uid "
                f"{st.st_uid}, not you (uid {uid}); {_fix_hint(path)}"
            )
        if comp != path and stat.S_ISDIR(st.st_mode) and (
            st.st_uid not in (uid, 0)
            or (st.st_mode & (stat.S_IWGRP | stat.S_IWOTH) and not st.st_mode & stat.S_ISVTX)
        ):
            raise CacheSecurityError(
                f"build cache {path} is not safe: {comp} (owner uid {st.st_uid}, mode "
                f"{stat.S_IMODE(st.st_mode):04o}) lets someone else rename the folders in it; "
                f"{_fix_hint(path)}"
            )
    try:
        st = os.stat(path)
    except FileNotFoundError as exc:
        raise CacheSecurityError(f"build cache {path} does not exist; {_fix_hint(path)}") from exc
    if not stat.S_ISDIR(st.st_mode):
        raise CacheSecurityError(f"build cache {path} is not a folder; {_fix_hint(path)}")
    if uid is None:
        return
    if st.st_uid != uid:
        raise CacheSecurityError(
            f"build cache {path} is owned by uid {st.st_uid}, not you (uid {uid}); "
            f"{_fix_hint(path)}"
        )
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise CacheSecurityError(
            f"build cache {path} is writable by group or others (mode "
            f"{stat.S_IMODE(st.st_mode):04o}); chmod 700 '{path}', or {_fix_hint(path)}"
        )


def private_dir(*parts: str, root: Path | None = None) -> Path:
    """The folder ``root/parts...`` (default :func:`cache_root`), created 0700 and checked."""
    base = Path(root) if root is not None else cache_root()
    base.parent.mkdir(parents=True, exist_ok=True)
    path = base
    for part in ("", *parts):
        path = path / part if part else path
        try:
            os.mkdir(path, 0o700)
        except FileExistsError:
            pass
        check_private_dir(path)
    return path


def untrusted_reason(path: Path) -> str | None:
    """Why the file ``path`` may not be loaded (``None``: a private regular file of ours)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return "absent"
    if not stat.S_ISREG(st.st_mode):
        return "not a regular file"
    uid = _uid()
    if uid is not None and st.st_uid != uid:
        return f"owned by uid {st.st_uid}, not by you (uid {uid})"
    if uid is not None and st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"writable by group or others (mode {stat.S_IMODE(st.st_mode):04o})"
    return None


def atomic_write(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` (mode 0600) through a temporary file and ``os.replace``."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o600)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def sha256(data: bytes) -> str:
    """Hex SHA-256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


@dataclass(frozen=True)
class ArtefactRecord:
    """What a cached artefact is and how to recognise its bytes (the ``.json`` beside it).

    Attributes:
        kind: the store's kind (``'nlp'``, ``'jit'``).
        key: the structure key the artefact was built for.
        sha256: SHA-256 of the artefact's bytes.
        size: number of bytes.
        toolkit_version: ``arpo-toolkit`` version that wrote it.
        casadi_version: CasADi version that wrote it.
        made_with: how it was made (compiler and flags, solver plugin ...); must equal
            what the reader would use.
        format: :data:`RECORD_FORMAT`.
    """

    kind: str
    key: str
    sha256: str
    size: int
    toolkit_version: str = TOOLKIT_VERSION
    casadi_version: str = CASADI_VERSION
    made_with: dict[str, Any] = field(default_factory=dict)
    format: int = RECORD_FORMAT


class ArtefactStore:
    """One kind of artefact in one private folder (``root/kind``), see the module docstring.

    Args:
        kind: sub-folder and record kind (``'nlp'``, ``'jit'``).
        root: the cache root (default :func:`cache_root`, read when the store is made).

    Raises:
        CacheSecurityError: the folder (or a component of its path) is not private.
    """

    def __init__(self, kind: str, root: Path | None = None) -> None:
        self.kind = kind
        self.directory = private_dir(kind, root=root)

    def path(self, name: str) -> Path:
        """Where the artefact ``name`` lives (its record is ``name + '.json'``)."""
        return self.directory / name

    def verified_path(
        self, name: str, key: str, made_with: Mapping[str, Any]
    ) -> tuple[Path | None, str]:
        """``(path, '')`` if artefact ``name`` may be loaded as is, else ``(None, reason)``.

        The bytes on disk are hashed; use :meth:`read` instead when the caller can load
        from memory (no window between the check and the load).
        """
        data, reason = self.read(name, key, made_with)
        return (self.path(name), "") if data is not None else (None, reason)

    def read(
        self, name: str, key: str, made_with: Mapping[str, Any]
    ) -> tuple[bytes | None, str]:
        """``(bytes, '')`` of a trusted artefact matching its record, else ``(None, reason)``."""
        check_private_dir(self.directory)
        art, rec = self.path(name), self.path(name + ".json")
        for p in (art, rec):
            why = untrusted_reason(p)
            if why is not None:
                return None, f"{p.name}: {why}"
        try:
            meta = json.loads(rec.read_text(encoding="utf-8"))
            want = ArtefactRecord(self.kind, key, "", 0, made_with=dict(made_with))
            for fld in ("kind", "key", "toolkit_version", "casadi_version", "format"):
                if meta.get(fld) != getattr(want, fld):
                    got, exp = meta.get(fld), getattr(want, fld)
                    return None, f"{rec.name}: {fld} is {got!r}, not {exp!r}"
            if meta.get("made_with") != json.loads(json.dumps(want.made_with)):
                return None, f"{rec.name}: made with {meta.get('made_with')}, not {want.made_with}"
            data = art.read_bytes()
        except (OSError, ValueError) as exc:
            return None, f"{rec.name}: unreadable ({exc})"
        if len(data) != meta.get("size") or sha256(data) != meta.get("sha256"):
            return None, f"{art.name}: size or SHA-256 differs from its record (truncated?)"
        return data, ""

    def write(self, name: str, key: str, data: bytes, made_with: Mapping[str, Any]) -> Path:
        """Store ``data`` as artefact ``name`` with its record (both atomically)."""
        check_private_dir(self.directory)
        rec = ArtefactRecord(self.kind, key, sha256(data), len(data), made_with=dict(made_with))
        atomic_write(self.path(name), data)
        atomic_write(self.path(name + ".json"), json.dumps(asdict(rec), indent=1).encode())
        return self.path(name)

    def write_file(self, name: str, key: str, src: Path, made_with: Mapping[str, Any]) -> Path:
        """Move the file ``src`` (in this folder) to artefact ``name``, then write its record."""
        data = Path(src).read_bytes()
        os.chmod(src, 0o600)
        os.replace(src, self.path(name))
        rec = ArtefactRecord(self.kind, key, sha256(data), len(data), made_with=dict(made_with))
        atomic_write(self.path(name + ".json"), json.dumps(asdict(rec), indent=1).encode())
        return self.path(name)


__all__ = [
    "CASADI_VERSION",
    "TOOLKIT_VERSION",
    "ArtefactRecord",
    "ArtefactStore",
    "CacheSecurityError",
    "atomic_write",
    "cache_enabled",
    "cache_root",
    "caching",
    "check_private_dir",
    "private_dir",
    "sha256",
    "untrusted_reason",
]
