"""Dispersion specification of a Monte-Carlo campaign: distributions, sweeps, seeding.

A campaign is ``P`` sweep points (the cartesian product of the swept value lists; ``P = 1``
without a sweep) times ``R`` replicates. Run ``i`` (``0 <= i < R P``) is at sweep point
``i % P`` and is replicate ``i // P``, so asking for more runs later *extends* a campaign
(the first ``R P`` runs keep their indices and parameters).

Reproducibility. Every random number of run ``i`` comes from a PCG64 stream seeded with
``numpy.random.SeedSequence([seed, s, tag, crc32(name)])`` where ``seed`` is the campaign
seed, ``s`` the run's *stream* (its replicate with common random numbers, the default, or
``i`` itself), ``tag`` 0 for a dispersed parameter and 1 for a named stream the run
function asks for (``RunParams.rng("noise")``), and ``name`` the parameter key or stream
name. Hence run ``i``'s parameters depend only on ``(spec, i)``: not on the number of
workers, the back end, the order of completion, or which other parameters are dispersed
(adding a parameter does not change the draws of the others).

Common random numbers (``common_random_numbers = true``, default): replicate ``r`` has the
same dispersed values and the same noise streams at every sweep point, so a difference
between sweep points is the effect of the swept value alone (variance reduction,
e.g. Glasserman, *Monte Carlo Methods in Financial Engineering*, Springer 2003, sec. 4.2).

The dict form (the scenario TOML's ``[dispersion]`` table)::

    [dispersion]
    seed = 20240611
    common_random_numbers = true          # optional
    [dispersion.parameters]
    "target.tumble_rate_deg_s" = { dist = "normal", mean = 3.0, std = 0.5, low = 0.0 }
    "chaser.mass_kg" = { dist = "uniform", low = 140.0, high = 160.0 }
    "sensors.position_noise_m" = { dist = "fixed", value = 0.01 }
    "sensors.attitude_noise_deg" = 0.1    # a bare value is fixed
    [dispersion.sweep]
    "controller.horizon_steps" = [10, 20, 40]

Keys are dotted scenario paths; an unquoted TOML dotted key (nested tables) is flattened to
the same dotted path. A normal distribution with bounds is truncated by *resampling* (the
default, ``truncate = "resample"``: draw until the value falls inside ``[low, high]``, which
gives the exact truncated normal law) or by *clipping* (``truncate = "clip"``: values
outside are set to the nearest bound, which puts probability mass on the bounds).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from dynamics.errors import ScenarioError

__all__ = [
    "CampaignSpec",
    "Distribution",
    "Fixed",
    "Normal",
    "RunParams",
    "Scalar",
    "Sweep",
    "Truncation",
    "Uniform",
    "apply_overrides",
    "parse_distribution",
]

#: A parameter value: what a TOML scalar can hold.
Scalar = float | int | str | bool

_KEY_RE = re.compile(r"^[A-Za-z0-9_\-]+(\.[A-Za-z0-9_\-]+)*$")
#: Smallest probability mass a truncated normal may keep inside its bounds.
_MIN_MASS = 1e-6
#: Resampling attempts before giving up (only reachable with mass close to _MIN_MASS).
_MAX_RESAMPLE = 100_000
_TAG_PARAMETER = 0
_TAG_STREAM = 1


def _check_key(key: Any, where: str) -> str:
    if not isinstance(key, str) or not _KEY_RE.match(key):
        raise ScenarioError(
            f"{where}: key {key!r} is not a dotted scenario path; use names like "
            "'target.tumble_rate_deg_s' (letters, digits, '_' or '-', separated by '.')"
        )
    return key


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ScenarioError(f"{where} must be a number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise ScenarioError(f"{where} must be finite, got {value!r}")
    return out


def _scalar(value: Any, where: str) -> Scalar:
    if isinstance(value, bool | str):
        return value
    if isinstance(value, int | np.integer):
        return int(value)
    return _number(value, where)


def _stream_rng(seed: int, stream: int, tag: int, name: str) -> np.random.Generator:
    crc = zlib.crc32(name.encode("utf-8"))
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, stream, tag, crc])))


def _normal_cdf(x: float) -> float:
    return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))


# --------------------------------------------------------------------------- distributions


class Truncation(str, Enum):
    """How a bounded normal keeps its draws inside ``[low, high]``."""

    RESAMPLE = "resample"
    """Draw again until inside (exact truncated normal)."""
    CLIP = "clip"
    """Set a draw outside the bounds to the nearest bound (mass on the bounds)."""


@dataclass(frozen=True)
class Normal:
    """Normal law ``N(mean, std^2)``, optionally truncated to ``[low, high]``.

    Attributes:
        mean: mean, in the unit of the parameter.
        std: standard deviation (>= 0; 0 gives ``mean`` every time).
        low, high: optional bounds (``low < high`` when both are given).
        truncate: ``Truncation.RESAMPLE`` (default) or ``Truncation.CLIP``; strings accepted.
    """

    mean: float
    std: float
    low: float | None = None
    high: float | None = None
    truncate: Truncation = Truncation.RESAMPLE

    def __post_init__(self) -> None:
        mean = _number(self.mean, "normal: mean")
        std = _number(self.std, "normal: std")
        if std < 0.0:
            raise ScenarioError(f"normal: std = {std!r} must be >= 0")
        low = None if self.low is None else _number(self.low, "normal: low")
        high = None if self.high is None else _number(self.high, "normal: high")
        if low is not None and high is not None and not low < high:
            raise ScenarioError(f"normal: low = {low!r} must be < high = {high!r}")
        try:
            trunc = Truncation(self.truncate)
        except ValueError:
            raise ScenarioError(
                f"normal: truncate = {self.truncate!r} is invalid; use 'resample' or 'clip'"
            ) from None
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "std", std)
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "truncate", trunc)
        lo = -math.inf if low is None else low
        hi = math.inf if high is None else high
        if std == 0.0:
            if not lo <= mean <= hi and trunc is Truncation.RESAMPLE:
                raise ScenarioError(
                    f"normal: std = 0 and mean = {mean!r} lies outside [{lo!r}, {hi!r}]"
                )
        elif trunc is Truncation.RESAMPLE:
            mass = _normal_cdf((hi - mean) / std) - _normal_cdf((lo - mean) / std)
            if mass < _MIN_MASS:
                raise ScenarioError(
                    f"normal(mean={mean!r}, std={std!r}) keeps only {mass:.2e} of its mass "
                    f"inside [{lo!r}, {hi!r}]; widen the bounds or use truncate = 'clip'"
                )

    def sample(self, rng: np.random.Generator) -> float:
        """One draw from ``rng``."""
        lo = -math.inf if self.low is None else self.low
        hi = math.inf if self.high is None else self.high
        if self.truncate is Truncation.CLIP:
            return float(min(max(rng.normal(self.mean, self.std), lo), hi))
        for _ in range(_MAX_RESAMPLE):
            x = float(rng.normal(self.mean, self.std))
            if lo <= x <= hi:
                return x
        raise ScenarioError(  # pragma: no cover - excluded by the mass check
            f"normal(mean={self.mean}, std={self.std}) found no value in [{lo}, {hi}]"
        )

    def to_dict(self) -> dict[str, Any]:
        """Dict form (inverse of :func:`parse_distribution`)."""
        out: dict[str, Any] = {"dist": "normal", "mean": self.mean, "std": self.std}
        if self.low is not None:
            out["low"] = self.low
        if self.high is not None:
            out["high"] = self.high
        if self.low is not None or self.high is not None:
            out["truncate"] = self.truncate.value
        return out


@dataclass(frozen=True)
class Uniform:
    """Uniform law on ``[low, high]`` (``low <= high``; equal bounds give ``low``)."""

    low: float
    high: float

    def __post_init__(self) -> None:
        low = _number(self.low, "uniform: low")
        high = _number(self.high, "uniform: high")
        if low > high:
            raise ScenarioError(f"uniform: low = {low!r} must be <= high = {high!r}")
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)

    def sample(self, rng: np.random.Generator) -> float:
        """One draw from ``rng``."""
        return float(rng.uniform(self.low, self.high))

    def to_dict(self) -> dict[str, Any]:
        """Dict form (inverse of :func:`parse_distribution`)."""
        return {"dist": "uniform", "low": self.low, "high": self.high}


@dataclass(frozen=True)
class Fixed:
    """A fixed value (number, string or boolean); no randomness."""

    value: Scalar

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _scalar(self.value, "fixed: value"))

    def sample(self, rng: np.random.Generator) -> Scalar:
        """The value (``rng`` is not used)."""
        return self.value

    def to_dict(self) -> dict[str, Any]:
        """Dict form (inverse of :func:`parse_distribution`)."""
        return {"dist": "fixed", "value": self.value}


#: A per-parameter law.
Distribution = Normal | Uniform | Fixed

_DISTS: dict[str, tuple[type, tuple[str, ...], tuple[str, ...]]] = {
    # name: (class, required fields, optional fields)
    "normal": (Normal, ("mean", "std"), ("low", "high", "truncate")),
    "uniform": (Uniform, ("low", "high"), ()),
    "fixed": (Fixed, ("value",), ()),
}


def parse_distribution(key: str, spec: Any) -> Distribution:
    """Build the distribution of parameter ``key`` from its dict form (or a bare value).

    ``{"dist": "normal", "mean": m, "std": s[, "low": a][, "high": b][, "truncate": t]}``,
    ``{"dist": "uniform", "low": a, "high": b}``, ``{"dist": "fixed", "value": v}`` or a
    bare scalar ``v`` (fixed). Raises ``ScenarioError`` naming the key on anything else.
    """
    if isinstance(spec, Normal | Uniform | Fixed):
        return spec
    if not isinstance(spec, Mapping):
        try:
            return Fixed(spec)
        except ScenarioError as exc:
            raise ScenarioError(f"dispersion.parameters.{key}: {exc}") from None
    name = spec.get("dist")
    if name not in _DISTS:
        raise ScenarioError(
            f"dispersion.parameters.{key}: unknown distribution dist = {name!r}; valid: "
            f"{', '.join(repr(k) for k in _DISTS)}"
        )
    cls, required, optional = _DISTS[name]
    given = {k: v for k, v in spec.items() if k != "dist"}
    missing = [k for k in required if k not in given]
    unknown = [k for k in given if k not in required + optional]
    if missing or unknown:
        raise ScenarioError(
            f"dispersion.parameters.{key}: {name} needs {list(required)}"
            + (f" (optional {list(optional)})" if optional else "")
            + (f"; missing {missing}" if missing else "")
            + (f"; unknown {unknown}" if unknown else "")
        )
    try:
        dist: Distribution = cls(**given)
    except ScenarioError as exc:
        raise ScenarioError(f"dispersion.parameters.{key}: {exc}") from None
    return dist


# --------------------------------------------------------------------------- sweep


@dataclass(frozen=True)
class Sweep:
    """Grid over named keys: the cartesian product of their value lists.

    Attributes:
        axes: ``((key, (v0, v1, ...)), ...)`` in order; the *last* key varies fastest.
    """

    axes: tuple[tuple[str, tuple[Scalar, ...]], ...] = ()

    def __post_init__(self) -> None:
        axes = []
        seen: set[str] = set()
        for item in self.axes:
            if not isinstance(item, Sequence) or len(item) != 2:
                raise ScenarioError(f"dispersion.sweep: expected (key, values) pairs, got {item!r}")
            key = _check_key(item[0], "dispersion.sweep")
            if key in seen:
                raise ScenarioError(f"dispersion.sweep: key {key!r} appears twice")
            seen.add(key)
            values = item[1]
            if isinstance(values, str | bytes) or not isinstance(values, Sequence):
                raise ScenarioError(
                    f"dispersion.sweep.{key}: expected a list of values, got {values!r}"
                )
            if len(values) == 0:
                raise ScenarioError(
                    f"dispersion.sweep.{key}: sweep over an empty list of values; give at "
                    "least one value or remove the key"
                )
            vals = tuple(_scalar(v, f"dispersion.sweep.{key}[{j}]") for j, v in enumerate(values))
            if len({json.dumps(v) for v in vals}) != len(vals):
                raise ScenarioError(f"dispersion.sweep.{key}: duplicate values in {list(vals)}")
            axes.append((key, vals))
        object.__setattr__(self, "axes", tuple(axes))

    @classmethod
    def from_dict(cls, table: Mapping[str, Any]) -> Sweep:
        """``{key: [values]}`` (nested tables flattened to dotted keys)."""
        return cls(tuple((k, v) for k, v in _flatten(table, "", leaf=_is_list).items()))

    @property
    def keys(self) -> tuple[str, ...]:
        """Swept keys, in order."""
        return tuple(k for k, _ in self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        """Number of values of each key."""
        return tuple(len(v) for _, v in self.axes)

    @property
    def n_points(self) -> int:
        """Number of grid points (1 without axes)."""
        return math.prod(self.shape)

    def point(self, index: int) -> dict[str, Scalar]:
        """Values of grid point ``index`` (C order: the last key varies fastest)."""
        if not 0 <= index < self.n_points:
            raise ScenarioError(f"sweep point {index} out of range [0, {self.n_points})")
        if not self.axes:
            return {}
        idx = np.unravel_index(index, self.shape)
        return {k: v[int(j)] for (k, v), j in zip(self.axes, idx, strict=True)}

    def points(self) -> Iterator[dict[str, Scalar]]:
        """All grid points in index order."""
        for combo in itertools.product(*(v for _, v in self.axes)):
            yield dict(zip(self.keys, combo, strict=True))

    def to_dict(self) -> dict[str, list[Scalar]]:
        """Dict form (inverse of :meth:`from_dict`)."""
        return {k: list(v) for k, v in self.axes}


def _is_distribution_leaf(value: Any) -> bool:
    return not isinstance(value, Mapping) or "dist" in value


def _is_list(value: Any) -> bool:
    return not isinstance(value, Mapping)


def _flatten(table: Mapping[str, Any], prefix: str, leaf: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = _check_key(f"{prefix}{k}", "dispersion")
        if leaf(v):
            out[key] = v
        else:
            if not v:
                raise ScenarioError(f"dispersion: table {key!r} is empty")
            out.update(_flatten(v, f"{key}.", leaf))
    return out


# --------------------------------------------------------------------------- run parameters


@dataclass(frozen=True)
class RunParams:
    """Everything that defines run ``run`` of a campaign (picklable, plain data).

    Attributes:
        run: global run index ``i``.
        point: sweep point ``i % P``.
        replicate: replicate ``i // P``.
        values: parameter values by dotted key (dispersed and swept).
        campaign_seed: the campaign seed.
        stream: index of the random streams of this run (replicate with common random
            numbers, else ``run``).
    """

    run: int
    point: int
    replicate: int
    values: dict[str, Scalar]
    campaign_seed: int
    stream: int

    def rng(self, name: str = "noise") -> np.random.Generator:
        """An independent generator for the run's own randomness (sensor noise ...).

        Different ``name``s give independent streams; the same ``(campaign seed, stream,
        name)`` always gives the same numbers (module docstring).
        """
        return _stream_rng(self.campaign_seed, self.stream, _TAG_STREAM, name)

    def get(self, key: str, default: Any = None) -> Any:
        """``values.get(key, default)``."""
        return self.values.get(key, default)

    def __getitem__(self, key: str) -> Scalar:
        return self.values[key]


# --------------------------------------------------------------------------- campaign spec


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign varies, and how (module docstring).

    Attributes:
        seed: campaign seed, an integer >= 0.
        parameters: dispersed parameters, dotted key -> distribution (dict forms and bare
            values accepted).
        sweep: grid of swept keys (``Sweep``, or a ``{key: [values]}`` dict).
        common_random_numbers: replicate ``r`` shares its draws across sweep points.
        name: campaign name (reports only).
        context: JSON-like description of what else defines the runs (e.g. the scenario
            table without ``[dispersion]``; dates and other non-JSON values are stored as
            their ``str``); part of the identity checked on resume.
    """

    seed: int
    parameters: Mapping[str, Any] = field(default_factory=dict)
    sweep: Any = field(default_factory=Sweep)
    common_random_numbers: bool = True
    name: str = "campaign"
    context: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise ScenarioError(f"dispersion.seed must be an integer >= 0, got {self.seed!r}")
        if self.seed < 0:
            raise ScenarioError(f"dispersion.seed must be an integer >= 0, got {self.seed!r}")
        object.__setattr__(self, "seed", int(self.seed))
        if not isinstance(self.parameters, Mapping):
            raise ScenarioError(
                f"dispersion.parameters must be a table, got {type(self.parameters).__name__}"
            )
        flat = _flatten(self.parameters, "", leaf=_is_distribution_leaf)
        params = {k: parse_distribution(k, v) for k, v in sorted(flat.items())}
        object.__setattr__(self, "parameters", params)
        sweep = self.sweep
        if isinstance(sweep, Mapping):
            sweep = Sweep.from_dict(sweep)
        if not isinstance(sweep, Sweep):
            raise ScenarioError(f"dispersion.sweep must be a table, got {sweep!r}")
        object.__setattr__(self, "sweep", sweep)
        both = sorted(set(params) & set(sweep.keys))
        if both:
            raise ScenarioError(
                f"dispersion: {both} both dispersed and swept; a key is either a parameter "
                "or a sweep axis"
            )
        if not isinstance(self.common_random_numbers, bool):
            raise ScenarioError(
                "dispersion.common_random_numbers must be true or false, got "
                f"{self.common_random_numbers!r}"
            )
        if not isinstance(self.name, str):
            raise ScenarioError(f"campaign name must be a string, got {self.name!r}")
        try:
            ctx = json.loads(
                json.dumps(dict(self.context), sort_keys=True, allow_nan=False, default=str)
            )
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"campaign context must be JSON-serialisable: {exc}") from None
        object.__setattr__(self, "context", ctx)

    @classmethod
    def from_dict(
        cls,
        table: Mapping[str, Any],
        name: str = "campaign",
        context: Mapping[str, Any] | None = None,
    ) -> CampaignSpec:
        """Build from the ``[dispersion]`` table (module docstring); unknown keys rejected."""
        if not isinstance(table, Mapping):
            raise ScenarioError(f"[dispersion] must be a table, got {type(table).__name__}")
        allowed = ("seed", "parameters", "sweep", "common_random_numbers")
        unknown = [k for k in table if k not in allowed]
        if unknown:
            raise ScenarioError(f"[dispersion]: unknown key(s) {unknown}; valid: {list(allowed)}")
        if "seed" not in table:
            raise ScenarioError("[dispersion]: 'seed' is required (an integer >= 0)")
        return cls(
            seed=table["seed"],
            parameters=table.get("parameters", {}),
            sweep=table.get("sweep", {}),
            common_random_numbers=table.get("common_random_numbers", True),
            name=name,
            context=context or {},
        )

    # ------------------------------------------------------------------ layout
    @property
    def n_points(self) -> int:
        """Number of sweep points ``P``."""
        return int(self.sweep.n_points)

    def total_runs(self, runs_per_point: int) -> int:
        """``R P`` for ``R = runs_per_point`` replicates."""
        if isinstance(runs_per_point, bool) or not isinstance(runs_per_point, int):
            raise ScenarioError(f"runs must be an integer >= 1, got {runs_per_point!r}")
        if runs_per_point < 1:
            raise ScenarioError(f"runs must be >= 1, got {runs_per_point}")
        return runs_per_point * self.n_points

    def run_params(self, run: int) -> RunParams:
        """Parameters of run ``run`` (a function of the spec and ``run`` alone)."""
        if isinstance(run, bool) or not isinstance(run, int | np.integer) or run < 0:
            raise ScenarioError(f"run index must be an integer >= 0, got {run!r}")
        run = int(run)
        point, replicate = run % self.n_points, run // self.n_points
        stream = replicate if self.common_random_numbers else run
        values: dict[str, Scalar] = {}
        for key, dist in self.parameters.items():
            values[key] = dist.sample(_stream_rng(self.seed, stream, _TAG_PARAMETER, key))
        values.update(self.sweep.point(point))
        return RunParams(run, point, replicate, values, self.seed, stream)

    # ------------------------------------------------------------------ identity
    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict form: ``{"name", "seed", "common_random_numbers",
        "parameters", "sweep", "context"}``."""
        return {
            "name": self.name,
            "seed": self.seed,
            "common_random_numbers": self.common_random_numbers,
            "parameters": {k: d.to_dict() for k, d in self.parameters.items()},
            "sweep": self.sweep.to_dict(),
            "context": dict(self.context),
        }

    def fingerprint(self) -> str:
        """SHA-256 of the canonical JSON of :meth:`to_dict` (hex)."""
        blob = json.dumps(self.to_dict(), sort_keys=True, allow_nan=False)
        return hashlib.sha256(blob.encode("utf-8")).hexdigest()


# --------------------------------------------------------------------------- overrides


def apply_overrides(base: Mapping[str, Any], values: Mapping[str, Any]) -> dict[str, Any]:
    """Deep copy of the nested dict ``base`` with each dotted key of ``values`` set.

    The path must exist in ``base`` (a typo in a dispersion key is an error, not a silently
    ignored new entry): ``ScenarioError`` names the key and the entries available there.
    """
    out: dict[str, Any] = copy.deepcopy(dict(base))
    for key, value in values.items():
        parts = key.split(".")
        node: Any = out
        for depth, part in enumerate(parts):
            if not isinstance(node, dict) or part not in node:
                here = ".".join(parts[:depth]) or "<top>"
                avail = sorted(node) if isinstance(node, dict) else []
                raise ScenarioError(
                    f"dispersion key {key!r}: no entry {part!r} under {here}; available: {avail}"
                )
            if depth == len(parts) - 1:
                if isinstance(node[part], dict):
                    raise ScenarioError(f"dispersion key {key!r} names a table, not a value")
                node[part] = value
            else:
                node = node[part]
    return out
