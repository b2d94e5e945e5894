"""Dispersion specs: validation, sampling laws, sweeps and reproducible seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from dynamics.errors import ScenarioError
from guidance.apps.campaign import (
    CampaignSpec,
    Fixed,
    Normal,
    Sweep,
    Truncation,
    Uniform,
    apply_overrides,
    parse_distribution,
)
from guidance.apps.campaign.demo import DEMO_NOMINAL, demo_spec

TABLE = {
    "seed": 11,
    "parameters": {
        "target.tumble_rate_deg_s": {"dist": "normal", "mean": 3.0, "std": 0.5, "low": 0.0},
        "chaser.mass_kg": {"dist": "uniform", "low": 140.0, "high": 160.0},
        "sensors": {  # an unquoted TOML dotted key arrives as nested tables
            "position_noise_m": {"dist": "fixed", "value": 0.01},
            "attitude_noise_deg": 0.1,
        },
    },
    "sweep": {"controller.horizon_steps": [10, 20, 40], "solver.name": ["ipopt", "sqp"]},
}


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({"dist": "gamma", "k": 2.0}, r"unknown distribution dist = 'gamma'"),
        ({"dist": "normal", "mean": 0.0, "std": -1.0}, r"std = -1.0 must be >= 0"),
        ({"dist": "uniform", "low": 2.0, "high": 1.0}, r"low = 2.0 must be <= high = 1.0"),
        (
            {"dist": "normal", "mean": 0.0, "std": 1.0, "low": 1.0, "high": 0.0},
            r"low = 1.0 must be < high = 0.0",
        ),
        ({"dist": "normal", "mean": 0.0}, r"missing \['std'\]"),
        ({"dist": "uniform", "low": 0.0, "high": 1.0, "mean": 3.0}, r"unknown \['mean'\]"),
        ({"dist": "normal", "mean": 0.0, "std": 1.0, "low": 8.0}, r"keeps only .* of its mass"),
        ({"dist": "normal", "mean": "a", "std": 1.0}, r"mean must be a number"),
        (
            {"dist": "normal", "mean": 0.0, "std": 1.0, "low": 0.0, "truncate": "fold"},
            r"truncate = 'fold' is invalid",
        ),
        ({"dist": "uniform", "low": 0.0, "high": math.inf}, r"high must be finite"),
    ],
)
def test_bad_distribution_is_a_named_error(spec: dict, match: str) -> None:
    """Each malformed [dispersion] entry raises ScenarioError naming the key and the fault."""
    with pytest.raises(ScenarioError, match=match) as info:
        parse_distribution("chaser.mass_kg", spec)
    assert "dispersion.parameters.chaser.mass_kg" in str(info.value)


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"seed": 1, "sweep": {"controller.kp": []}}, r"sweep over an empty list of values"),
        ({"seed": 1, "sweep": {"controller.kp": [1, 2, 1]}}, r"duplicate values"),
        ({"seed": 1, "sweep": {"controller.kp": 3}}, r"expected a list of values"),
        ({"seed": -1}, r"seed must be an integer >= 0"),
        ({"seed": 1.5}, r"seed must be an integer >= 0"),
        ({"parameters": {}}, r"'seed' is required"),
        ({"seed": 1, "runs": 5}, r"unknown key\(s\) \['runs'\]"),
        ({"seed": 1, "parameters": {"bad key!": 1.0}}, r"not a dotted scenario path"),
        (
            {"seed": 1, "parameters": {"a.b": 1.0}, "sweep": {"a.b": [1.0, 2.0]}},
            r"both dispersed and swept",
        ),
        ({"seed": 1, "common_random_numbers": "yes"}, r"must be true or false"),
    ],
)
def test_bad_campaign_table_is_a_named_error(table: dict, match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        CampaignSpec.from_dict(table)


def test_bad_runs_and_run_index() -> None:
    spec = CampaignSpec.from_dict(TABLE)
    with pytest.raises(ScenarioError, match="runs must be >= 1"):
        spec.total_runs(0)
    with pytest.raises(ScenarioError, match="run index must be an integer >= 0"):
        spec.run_params(-1)


# --------------------------------------------------------------------------- parsing


def test_table_parses_flattens_and_round_trips() -> None:
    """Nested tables become dotted keys; to_dict -> from_dict gives the same spec."""
    spec = CampaignSpec.from_dict(TABLE)
    assert set(spec.parameters) == {
        "target.tumble_rate_deg_s",
        "chaser.mass_kg",
        "sensors.position_noise_m",
        "sensors.attitude_noise_deg",
    }
    assert spec.parameters["sensors.attitude_noise_deg"] == Fixed(0.1)
    assert spec.parameters["target.tumble_rate_deg_s"] == Normal(3.0, 0.5, 0.0, None)
    assert spec.n_points == 6 and spec.total_runs(5) == 30
    d = spec.to_dict()
    again = CampaignSpec(
        seed=d["seed"],
        parameters=d["parameters"],
        sweep=d["sweep"],
        common_random_numbers=d["common_random_numbers"],
        name=d["name"],
        context=d["context"],
    )
    assert again.to_dict() == d and again.fingerprint() == spec.fingerprint()
    assert [spec.run_params(i).values for i in range(12)] == [
        again.run_params(i).values for i in range(12)
    ]


def test_sweep_grid_is_the_cartesian_product_last_key_fastest() -> None:
    sw = Sweep.from_dict({"a": [1, 2], "b": ["x", "y", "z"]})
    pts = list(sw.points())
    assert sw.n_points == 6 and len(pts) == 6
    assert pts[0] == {"a": 1, "b": "x"} and pts[1] == {"a": 1, "b": "y"}
    assert [sw.point(i) for i in range(6)] == pts
    assert {(p["a"], p["b"]) for p in pts} == {(a, b) for a in (1, 2) for b in "xyz"}


def test_run_layout_point_and_replicate() -> None:
    """Run i is at point i % P, replicate i // P: more runs extend, never renumber."""
    spec = CampaignSpec.from_dict(TABLE)
    for i in (0, 5, 6, 29):
        p = spec.run_params(i)
        assert (p.point, p.replicate) == (i % 6, i // 6)
        assert (
            p.values["controller.horizon_steps"]
            == spec.sweep.point(i % 6)["controller.horizon_steps"]
        )


# --------------------------------------------------------------------------- reproducibility


def test_run_parameters_depend_on_seed_and_index_only() -> None:
    """Drawing runs in any order, from a new spec object, gives the same values; another
    seed gives other values."""
    a = CampaignSpec.from_dict(TABLE)
    order = np.random.default_rng(0).permutation(40)
    fwd = {i: a.run_params(i).values for i in range(40)}
    b = CampaignSpec.from_dict(dict(TABLE))
    shuffled = {int(i): b.run_params(int(i)).values for i in order}
    assert fwd == shuffled
    other = CampaignSpec.from_dict({**TABLE, "seed": 12})
    assert other.run_params(0).values["chaser.mass_kg"] != fwd[0]["chaser.mass_kg"]


def test_adding_a_parameter_keeps_the_other_draws() -> None:
    """Streams are keyed by parameter name: adding one dispersion does not shift the rest."""
    base = CampaignSpec(seed=3, parameters={"x.a": {"dist": "uniform", "low": 0, "high": 1}})
    more = CampaignSpec(
        seed=3,
        parameters={
            "x.a": {"dist": "uniform", "low": 0, "high": 1},
            "w.b": {"dist": "normal", "mean": 0, "std": 1},
        },
    )
    assert [base.run_params(i)["x.a"] for i in range(10)] == [
        more.run_params(i)["x.a"] for i in range(10)
    ]


def test_common_random_numbers_across_sweep_points() -> None:
    """With CRN (default) replicate r has the same draws and noise at every sweep point."""
    crn = demo_spec(5, {"controller.kp_scale": [0.5, 1.0, 2.0]})
    p0, p1 = crn.run_params(3), crn.run_params(4)  # replicate 1 at points 0 and 1
    assert p0.replicate == p1.replicate == 1 and p0.point != p1.point
    assert {k: v for k, v in p0.values.items() if k != "controller.kp_scale"} == {
        k: v for k, v in p1.values.items() if k != "controller.kp_scale"
    }
    assert p0.rng("noise").normal() == p1.rng("noise").normal()
    assert p0.rng("noise").normal() != p0.rng("other").normal()
    ind = CampaignSpec(
        seed=5, parameters=crn.parameters, sweep=crn.sweep, common_random_numbers=False
    )
    assert ind.run_params(3)["chaser.mass_kg"] != ind.run_params(4)["chaser.mass_kg"]


# --------------------------------------------------------------------------- sampling laws


def _draws(dist: Normal | Uniform, n: int = 20000) -> np.ndarray:
    rng = np.random.default_rng(1234)
    return np.array([dist.sample(rng) for _ in range(n)])


def test_resampled_normal_is_the_truncated_normal_law() -> None:
    """Resampling gives the truncated normal: KS test against scipy.stats.truncnorm and the
    analytic mean mu + sigma (phi(a) - phi(b)) / (Phi(b) - Phi(a)) (Johnson, Kotz &
    Balakrishnan, Continuous Univariate Distributions vol. 1, 1994, eq. 13.134)."""
    mu, sig, lo, hi = 1.0, 2.0, 0.0, 4.0
    x = _draws(Normal(mu, sig, lo, hi))
    a, b = (lo - mu) / sig, (hi - mu) / sig
    assert x.min() >= lo and x.max() <= hi
    assert stats.kstest(x, stats.truncnorm(a, b, loc=mu, scale=sig).cdf).pvalue > 1e-3
    mean = mu + sig * (stats.norm.pdf(a) - stats.norm.pdf(b)) / (
        stats.norm.cdf(b) - stats.norm.cdf(a)
    )
    assert abs(x.mean() - mean) < 4.0 * x.std() / math.sqrt(x.size)


def test_clipped_normal_puts_the_tail_mass_on_the_bound() -> None:
    """Clipping: P(X = low) = Phi((low - mu) / sigma); above the bound the law is normal."""
    mu, sig, lo = 0.0, 1.0, -0.5
    x = _draws(Normal(mu, sig, low=lo, truncate=Truncation.CLIP))
    frac = np.mean(x == lo)
    p = stats.norm.cdf((lo - mu) / sig)
    assert abs(frac - p) < 4.0 * math.sqrt(p * (1 - p) / x.size)
    assert x.min() == lo


def test_uniform_moments_and_fixed() -> None:
    """U(a, b): mean (a + b)/2, variance (b - a)^2 / 12; Fixed returns its value."""
    x = _draws(Uniform(-1.0, 3.0))
    assert x.min() >= -1.0 and x.max() <= 3.0
    assert abs(x.mean() - 1.0) < 4.0 * math.sqrt(16 / 12 / x.size)
    assert abs(x.var() - 16.0 / 12.0) < 0.05
    assert Fixed("ipopt").sample(np.random.default_rng()) == "ipopt"
    assert Normal(2.0, 0.0).sample(np.random.default_rng()) == 2.0


# --------------------------------------------------------------------------- overrides


def test_apply_overrides_sets_paths_and_rejects_typos() -> None:
    cfg = apply_overrides(DEMO_NOMINAL, {"chaser.mass_kg": 90.0, "controller.kp_scale": 2.0})
    assert cfg["chaser"]["mass_kg"] == 90.0 and cfg["controller"]["kp_scale"] == 2.0
    assert DEMO_NOMINAL["chaser"]["mass_kg"] == 100.0  # base untouched
    with pytest.raises(ScenarioError, match=r"no entry 'mas_kg' under chaser; available"):
        apply_overrides(DEMO_NOMINAL, {"chaser.mas_kg": 1.0})
    with pytest.raises(ScenarioError, match="names a table"):
        apply_overrides(DEMO_NOMINAL, {"chaser": 1.0})
