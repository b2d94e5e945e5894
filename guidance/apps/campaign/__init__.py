"""Monte-Carlo campaigns and parameter sweeps.

Declare what varies (:class:`CampaignSpec`: per-parameter distributions, a sweep grid, a
seed), give a picklable run function ``run_fn(RunParams) -> RunResult``, and call
:func:`run_campaign`: runs execute on a local process pool (default) or a Dask cluster,
each result is persisted as it finishes (an interrupted campaign resumes where it stopped),
and the summary (success rate with a Wilson interval, metric percentiles, tables, plots) is
written to the campaign folder.

Modules: ``dispersion`` (specs, sampling), ``executor`` (back ends), ``store``
(persistence, resume), ``summary`` (statistics, CSV), ``plots``, ``runner``
(:func:`run_campaign`), ``demo`` (a cheap real closed-loop run function).
"""

from __future__ import annotations

from guidance.apps.campaign.dispersion import (
    CampaignSpec,
    Fixed,
    Normal,
    RunParams,
    Sweep,
    Truncation,
    Uniform,
    apply_overrides,
    parse_distribution,
)
from guidance.apps.campaign.executor import (
    CampaignError,
    DaskExecutor,
    Executor,
    LocalPoolExecutor,
    RunOutcome,
    RunResult,
    SerialExecutor,
)
from guidance.apps.campaign.runner import run_campaign, summarize_campaign
from guidance.apps.campaign.store import CampaignStore
from guidance.apps.campaign.summary import NAMED_METRICS, CampaignSummary, wilson_interval

__all__ = [
    "NAMED_METRICS",
    "CampaignError",
    "CampaignSpec",
    "CampaignStore",
    "CampaignSummary",
    "DaskExecutor",
    "Executor",
    "Fixed",
    "LocalPoolExecutor",
    "Normal",
    "RunOutcome",
    "RunParams",
    "RunResult",
    "SerialExecutor",
    "Sweep",
    "Truncation",
    "Uniform",
    "apply_overrides",
    "parse_distribution",
    "run_campaign",
    "summarize_campaign",
    "wilson_interval",
]
