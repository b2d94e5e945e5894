"""The ``arpo`` command line.

Every failure of every subcommand is ONE line on stderr (what, where, the fix) and one of
the exit statuses of :data:`EXIT_CODES`; tracebacks are shown only with ``--debug``:

* 0: done; 1: the command ran but its result fails its criteria (not docked, a
  verification or validation check failed);
* 2: bad input (command-line option, scenario file: the key and its unit are named);
* 3: solver or physics failure (the NLP did not converge, an integrator failed);
* 4: a file or folder cannot be read or written, holds another kind of output, or is
  incomplete / inconsistent with its manifest (``guidance.io.folders``);
* 5: internal error (a bug: any other exception; ``--debug`` shows its traceback);
* 130: interrupted.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

from dynamics import __version__
from dynamics.errors import ArpoError, ModelParameterError, ScenarioError, SolverError
from guidance.apps.examples import add_examples_parser, add_schema_parser
from guidance.io.export.errors import ExportFormatError
from guidance.io.folders import OutputFolderError

Handler = Callable[[argparse.Namespace], int]

#: Help of every SCENARIO argument: a path or the name of a shipped scenario.
_SCENARIO_HELP = (
    "scenario TOML file, or the name of a shipped scenario (e.g. {example}; "
    "'arpo examples list')"
)

#: Exit statuses of every ``arpo`` command (module docstring).
EXIT_CODES: dict[int, str] = {
    0: "done",
    1: "the command ran but its result fails its criteria (not docked, a verification or "
       "validation check failed)",
    2: "bad input: a command-line option or a scenario key (named in the message)",
    3: "solver or physics failure (the NLP did not converge, an integrator failed)",
    4: "a file or folder cannot be read or written, holds another kind of output, or is "
       "incomplete or inconsistent with its manifest",
    5: "internal error: a bug of the toolkit (run again with --debug for the traceback)",
    130: "interrupted",
}

EXIT_OK, EXIT_CRITERIA, EXIT_INPUT, EXIT_SOLVER, EXIT_IO, EXIT_INTERNAL = 0, 1, 2, 3, 4, 5


def _one_line(text: str) -> str:
    """``text`` with every run of white space (new lines included) made one space."""
    return " ".join(str(text).split())


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_INPUT, f"{self.prog}: error: {_one_line(message)} (see "
                              f"{self.prog} --help)\n")


def _number(value: float | None, option: str, unit: str, lo: float, hi: float,
            lo_open: bool = True) -> None:
    """Refuse a non-finite or out-of-range command-line number, naming ``option``."""
    if value is None:
        return
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        left = "(" if lo_open else "["
        raise ScenarioError(
            f"{option} {value!r}: expected a finite number in {left}{lo:g}, {hi:g}] {unit}"
            .rstrip()
        )


def _integer(value: int | None, option: str, lo: int, hi: int) -> None:
    """Refuse an out-of-range command-line integer, naming ``option``."""
    if value is not None and not lo <= value <= hi:
        raise ScenarioError(f"{option} {value}: expected an integer in [{lo}, {hi}]")


def _add_simulate(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "simulate",
        help="propagate a chaser and a tumbling target in LEO and plot their relative motion",
        description=(
            "Propagate a chaser and an uncontrolled tumbling target about the Earth with "
            "two-body + J2 gravity and full-body gravity-gradient moments (CVODES), then "
            "write the trajectory (NPZ, CSV) and plots of the motion in the target's LVLH "
            "frame, the target's tumble and the conservation errors."
        ),
    )
    p.add_argument(
        "--out", default="arpo-out/simulate", help="output folder (default: %(default)s)"
    )
    p.add_argument(
        "--duration", type=float, default=5700.0, help="simulated time in s (default: %(default)s)"
    )
    p.add_argument(
        "--step", type=float, default=5.0, help="output sample interval in s (default: %(default)s)"
    )
    p.add_argument(
        "--altitude-km",
        type=float,
        default=500.0,
        help="target circular orbit altitude in km (default: %(default)s)",
    )
    p.add_argument(
        "--tumble-deg-s",
        type=float,
        default=3.0,
        help="target tumble rate magnitude in deg/s (default: %(default)s)",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")

    def run(args: argparse.Namespace) -> int:
        from guidance.apps.simulate import SimulateConfig, run_simulate
        from guidance.io.folders import prepare_output_folder

        _number(args.duration, "--duration", "s", 0.0, 1e7)
        _number(args.step, "--step", "s", 0.0, args.duration)
        _number(args.altitude_km, "--altitude-km", "km", 100.0, 100_000.0, lo_open=False)
        _number(args.tumble_deg_s, "--tumble-deg-s", "deg/s", 0.0, 90.0)
        prepare_output_folder(args.out, "simulate")
        cfg = SimulateConfig(
            duration_s=args.duration,
            step_s=args.step,
            altitude_m=args.altitude_km * 1e3,
            tumble_rate_rad_s=args.tumble_deg_s * 3.141592653589793 / 180.0,
        )
        run_simulate(cfg, args.out, plots=not args.no_plots)
        return 0

    p.set_defaults(handler=run)


def _scenario_case(name: str) -> Any:
    """The validation case of a VSCMG slew scenario (``ScenarioError`` for another kind)."""
    from guidance.scenario import load_scenario
    from guidance.scenario.shipped import resolve_scenario
    from guidance.validation.cases_vscmg_slew import vscmg_slew_case
    from ocp.problems import VscmgSlewSpec

    scenario = load_scenario(resolve_scenario(name))
    if not isinstance(scenario.spec, VscmgSlewSpec):
        raise ScenarioError(
            f"{scenario.source}: --scenario takes a VSCMG slew ([scenario] kind = 'slew' with "
            f"[actuators] type = 'vscmg'), got a {scenario.kind.value} scenario with "
            f"{type(scenario.spec).__name__}; e.g. --scenario slew_vscmg"
        )
    return vscmg_slew_case(scenario.spec, scenario.solver, scenario.name)


def _add_validate(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "validate",
        help="cross-check the models against Basilisk and closed forms, write validation.md",
        description=(
            "Run the validation cases (our models vs Basilisk, which needs the optional "
            "'validation' extra, and vs analytic solutions) and write validation.md with the "
            "setup, compared quantities, worst differences, tolerances and pass/fail of each "
            "case, plus one plot per case. Exit status 1 when a case fails."
        ),
    )
    p.add_argument(
        "--out", default="arpo-out/validate", help="report folder (default: %(default)s)"
    )
    p.add_argument(
        "--case",
        action="append",
        dest="cases",
        metavar="NAME",
        help="run only this case (repeatable); default: all",
    )
    p.add_argument("--quick", action="store_true", help="shortened durations, same tolerances")
    p.add_argument(
        "--scenario",
        metavar="SCENARIO",
        help="also validate this VSCMG slew scenario (a path or a shipped name, e.g. "
        "slew_vscmg): its optimal motor torques flown by our model and by Basilisk; alone, "
        "without --case, only this case runs",
    )

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from guidance.validation import run_validation

        extra = [] if args.scenario is None else [_scenario_case(args.scenario)]
        cases = args.cases
        report = run_validation(
            Path(args.out), cases, progress=lambda m: print(m, flush=True), quick=args.quick,
            extra=extra,
        )
        print(report.summary())
        print(f"[validate] wrote {report.report_path}")
        return 0 if report.passed else 1

    p.set_defaults(handler=run)


def _add_bridge(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "bridge",
        help="fly our SE(3) tracker inside a Basilisk simulation along a reference",
        description=(
            "Run a Basilisk-bridge scenario (e.g. the shipped basilisk_bridge): Basilisk "
            "propagates the chaser (point mass + J2, extForceTorque) while our SE(3) tracker "
            "runs as a Basilisk Python module following the scenario's reference; prints the "
            "tracking errors against the stated bound and against the same reference flown "
            "by the toolkit's own loop. --solve DIR flies the reference of an arpo solve "
            "docking folder; --attitude-actuator vscmg puts Basilisk's vscmgStateEffector "
            "with the solved scenario's units on the chaser, our steering law and servo as "
            "its torque allocation. Needs the 'validation' extra. Exit status 1 when an "
            "error leaves its bound."
        ),
    )
    p.add_argument("scenario", help="bridge scenario: "
                   + _SCENARIO_HELP.format(example="basilisk_bridge"))  # fmt: skip
    p.add_argument("--duration", type=float, default=None, metavar="S", help="shorten the run")
    p.add_argument(
        "--export-reference", metavar="PATH", default=None, help="write the reference (NPZ)"
    )
    p.add_argument("--solve", metavar="DIR", default=None,
                   help="fly the reference of this arpo solve folder (a docking scenario) "
                   "with its chaser, instead of the scenario's ([reference] solve_dir)")
    p.add_argument("--attitude-actuator", default=None, choices=("ideal", "vscmg"),
                   help="ideal: extForceTorque applies the torque; vscmg: Basilisk's "
                   "vscmgStateEffector with the solved scenario's units and our steering "
                   "law as the allocation ([chaser] attitude_actuator)")

    def run(args: argparse.Namespace) -> int:
        from guidance.apps.bridge.__main__ import run_bridge

        _number(args.duration, "--duration", "s", 0.0, 1e7)
        if args.export_reference:
            _output_file(args.export_reference, "--export-reference")
        try:
            return run_bridge(args.scenario, args.duration, args.export_reference,
                              args.solve, args.attitude_actuator)
        except ImportError as exc:
            print(f"arpo bridge: error: {_one_line(str(exc))} (the bridge needs Basilisk: "
                  "pip install '.[validation]')", file=sys.stderr)
            return EXIT_INPUT

    p.set_defaults(handler=run)


def _add_animate(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "animate",
        help="3-D animation of an approach (GIF, or MP4 with ffmpeg)",
        description=(
            "Render a 3-D animation of the approach in a closed-loop run folder (arpo nmpc / "
            "arpo track) or an arpo solve output folder: target and "
            "chaser bodies with their axes and docking ports, the approach cone and keep-out "
            "sphere, the chaser's path and thrust, with a time/range/speed overlay and a "
            "camera that zooms in as the range shrinks. The output's suffix picks the "
            "format: .gif (always) or .mp4/.mov/.mkv (needs ffmpeg on PATH)."
        ),
    )
    p.add_argument(
        "dir",
        metavar="DIR",
        help="closed-loop run folder (steps.csv, manifest.json) or arpo solve output folder",
    )
    p.add_argument(
        "--out", default=None, metavar="FILE", help="output file (default: DIR/approach.gif)"
    )
    p.add_argument(
        "--frame",
        choices=("lvlh", "target"),
        default="lvlh",
        help="display frame: the target's LVLH frame, or its body frame, where the target "
        "stands still (default: %(default)s)",
    )
    p.add_argument("--fps", type=int, default=20, help="frames per second (default: %(default)s)")
    p.add_argument(
        "--frames", type=int, default=200, help="most frames of motion (default: %(default)s)"
    )
    p.add_argument("--dpi", type=int, default=100, help="resolution (default: %(default)s)")
    p.add_argument(
        "--hold", type=float, default=1.5, metavar="S",
        help="seconds on the final state at the end (default: %(default)s)",
    )
    p.add_argument(
        "--fixed-view", action="store_true", help="one fixed view instead of the zooming camera"
    )
    p.add_argument("--still", metavar="PNG", default=None, help="also write the last frame as PNG")
    p.add_argument("--incomplete", action="store_true",
                   help="draw a closed-loop run that has not ended (killed or still running), "
                   "labelled incomplete; without it such a folder is refused (exit 4)")

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from guidance.apps.animate import AnimationOptions, animate, load_approach, render_still

        _integer(args.fps, "--fps", 1, 120)
        _integer(args.frames, "--frames", 1, 100_000)
        _integer(args.dpi, "--dpi", 10, 1200)
        _number(args.hold, "--hold", "s", 0.0, 3600.0, lo_open=False)
        out = Path(args.out) if args.out else Path(args.dir) / "approach.gif"
        _output_file(out, "--out")
        if args.still:
            _output_file(Path(args.still), "--still")
        frames = load_approach(args.dir, args.frame, allow_incomplete=args.incomplete)
        opts = AnimationOptions(fps=args.fps, max_frames=args.frames, dpi=args.dpi,
                                hold_s=args.hold, zoom=not args.fixed_view)
        animate(frames, out, opts, progress=lambda m: print(m, flush=True))
        if args.still:
            print(f"[animate] wrote {render_still(frames, args.still, options=opts)}")
        return 0

    p.set_defaults(handler=run)


def _add_solve(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "solve",
        help="solve a scenario's optimal-control problem, verify it, export the reference",
        description=(
            "Load a scenario TOML file (docking to a tumbling target, LVLH transfer or "
            "attitude slew; 'arpo schema' lists every key), build and solve its optimal-control "
            "problem, re-simulate the optimal controls with CVODES and check every constraint "
            "margin between the nodes, then write reference.npz, reference.csv, "
            "manifest.json, the CCSDS OEM/AEM (when the scenario has an epoch) and PNG plots. "
            "Exit status 3 when the solve fails (one line on stderr; the manifest records "
            "why; no reference is written), 1 when a verification check fails, 2 on bad "
            "input, 4 when --out cannot be written or holds another kind of output."
        ),
    )
    p.add_argument("scenario", help=_SCENARIO_HELP.format(example="docking_tumbling"))
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default: arpo-out/<scenario file name>)")
    p.add_argument("--N", type=int, default=None, metavar="N",
                   help="override [discretisation] N (control intervals)")
    p.add_argument("--solver", choices=("ipopt", "fatrop", "sqp"), default=None,
                   help="override [solver] name (another solver starts from its defaults)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--no-cache", action="store_true",
                   help="build the NLP solvers afresh: do not load or store them in the build "
                   "cache ($ARPO_CACHE, default ~/.cache/arpo)")  # fmt: skip

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from guidance.apps.solve import solve_scenario
        from guidance.scenario import load_scenario
        from guidance.scenario.shipped import resolve_scenario

        _integer(args.N, "--N", 1, 10_000)
        path = resolve_scenario(args.scenario)
        scenario = load_scenario(path)
        if args.N is not None or args.solver is not None:
            scenario = scenario.with_overrides(N=args.N, solver=args.solver)
        out = args.out or str(Path("arpo-out") / path.stem)
        outcome = solve_scenario(
            scenario, out, progress=lambda m: print(m, flush=True),
            plots=False if args.no_plots else None, cache=False if args.no_cache else None,
        )
        manifest = outcome.files.get("manifest")
        if outcome.failure is not None:
            raise SolverError(f"the solve failed: {outcome.failure} (recorded in {manifest}; "
                              "no reference written)")
        if not outcome.verified:
            bad = ", ".join(n for n, c in outcome.checks.items() if not c.ok)
            print(f"arpo solve: verification failed: {bad} out of bounds (figures in "
                  f"{manifest})", file=sys.stderr)
        return outcome.exit_code

    p.set_defaults(handler=run)


def _add_export(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "export",
        help="convert a reference saved by 'arpo solve' to CSV, NPZ, CCSDS OEM or AEM",
        description=(
            "Read RESULT_DIR/reference.npz and RESULT_DIR/manifest.json written by "
            "'arpo solve' and write the reference in another format: csv, npz, oem (chaser "
            "inertial position and velocity) or aem (chaser attitude and rates). OEM and AEM "
            "need the scenario's epoch_utc; they are sampled so that their stated two-point "
            "Hermite interpolation reproduces the reference within 1e-6 m, 1e-6 m/s and "
            "1e-6 rad (said in their COMMENT lines; docs/user-guide.md lists what a consumer "
            "must assume). refinement-csv and refinement-md write the mesh-refinement "
            "history (RESULT_DIR/refinement.npz) of a solve with [refinement] as a table."
        ),
    )
    p.add_argument("result_dir", help="folder written by 'arpo solve'")
    p.add_argument("--to", required=True,
                   choices=("csv", "npz", "oem", "aem", "refinement-csv", "refinement-md"),
                   help="output format (refinement-csv / refinement-md: the mesh-refinement "
                   "history of a solve with [refinement], one row per solve)")  # fmt: skip
    p.add_argument("--out", required=True, metavar="FILE", help="output file")
    p.add_argument("--aem-version", choices=("2.0", "1.0"), default="2.0",
                   help="AEM version: 2.0 (CCSDS 504.0-B-2, QUATERNION/ANGVEL, default) or 1.0 "
                        "(504.0-B-1, QUATERNION/RATE with 3-2-1 Euler rates, older readers)")

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from guidance.apps.solve import convert_result

        _output_file(Path(args.out), "--out")
        if args.aem_version != "2.0" and args.to != "aem":
            raise ModelParameterError(
                f"export: --aem-version {args.aem_version} applies to --to aem only, not "
                f"--to {args.to}; drop it"
            )
        path = convert_result(args.result_dir, args.to, args.out, aem_version=args.aem_version)
        print(f"[export] wrote {path}")
        return 0

    p.set_defaults(handler=run)


def _add_campaign(sub: argparse._SubParsersAction[_Parser]) -> None:
    p = sub.add_parser(
        "campaign",
        help="Monte-Carlo dispersions of a docking scenario flown in closed loop",
        description=(
            "Run the Monte-Carlo campaign declared by the scenario's [dispersion] table "
            "(seed, parameter distributions, optional sweep): each run sets its drawn values "
            "in the scenario and flies the docking in closed loop (NMPC on the truth plant, "
            "or tracking of the solved reference with --mode track). Runs execute on a local "
            "process pool, a Dask LocalCluster (--dask-local) or an existing Dask scheduler; "
            "each result is saved as it finishes, so running the same command again resumes "
            "an interrupted campaign and a larger --runs extends it. Writes summary.csv, "
            "stats.csv, summary.json and plots into the folder and prints the summary. Exit "
            "status 0 when the campaign completed (failed runs are listed), 2 on bad input."
        ),
    )
    p.add_argument("scenario", help="with a [dispersion] table: "
                   + _SCENARIO_HELP.format(example="docking_tumbling"))  # fmt: skip
    p.add_argument("--runs", type=int, required=True, metavar="N",
                   help="runs (replicates per sweep point)")
    p.add_argument("--out", required=True, metavar="DIR", help="campaign folder (created or "
                   "resumed)")  # fmt: skip
    p.add_argument("--workers", type=int, default=None, metavar="K",
                   help="worker processes (default: the number of cores)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", default=None, metavar="ADDR",
                       help="address of a running Dask scheduler (tcp://host:8786)")
    where.add_argument("--dask-local", action="store_true",
                       help="run on a Dask LocalCluster of --workers processes")
    p.add_argument("--mode", choices=("nmpc", "track"), default="nmpc",
                   help="closed-loop controller (default: %(default)s)")
    p.add_argument("--t-final", type=float, default=None, metavar="S",
                   help="simulated time limit per run in s (default: the scenario's)")
    p.add_argument("--retry-failed", action="store_true",
                   help="run again the runs recorded as failed (raised)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from guidance.apps.campaign import run_campaign
        from guidance.apps.campaign.docking_run import docking_campaign, failed_and_undocked
        from guidance.apps.campaign.store import read_rows
        from guidance.io.folders import prepare_output_folder
        from guidance.scenario.shipped import resolve_scenario

        _integer(args.runs, "--runs", 1, 1_000_000)
        _integer(args.workers, "--workers", 1, 4096)
        _number(args.t_final, "--t-final", "s", 0.0, 1e6)
        spec, run_fn = docking_campaign(resolve_scenario(args.scenario), args.mode, args.t_final)
        prepare_output_folder(args.out, "campaign")
        summary = run_campaign(
            spec, run_fn, args.out, args.runs, workers=args.workers,
            scheduler=args.scheduler, dask_local=args.dask_local,
            progress=not args.no_progress, retry_failed=args.retry_failed,
            plots=not args.no_plots,
        )  # fmt: skip
        print(summary.format())
        rows = [r for r in read_rows(args.out) if int(r["run"]) < summary.total_runs]
        failed, undocked = failed_and_undocked(rows)
        if failed:
            print(f"failed runs ({len(failed)}): {', '.join(map(str, failed))}")
        if undocked:
            print(f"runs that did not dock ({len(undocked)}): {', '.join(map(str, undocked))}")
        if summary.completed:
            rate = sum(float(r.get("duration_s", 0.0)) for r in rows) / summary.completed
            print(f"compute time: {summary.compute_time_s:.0f} s in the workers "
                  f"({rate:.1f} s a run)")  # fmt: skip
        out = Path(args.out)
        for name in ("summary.csv", "stats.csv", "summary.json"):
            print(f"[campaign] wrote {out / name}")
        if not args.no_plots:
            for png in sorted((out / "plots").glob("*.png")):
                print(f"[campaign] wrote {png}")
        return 0

    p.set_defaults(handler=run)


_CLOSED_LOOP_TEXT = {
    "nmpc": (
        "fly a docking scenario in closed loop with the NMPC on the truth plant",
        "Fly the docking scenario's chaser to the tumbling target in closed loop: the docking "
        "NMPC (real-time iteration by default; [closed_loop.nmpc]) against the truth plant "
        "(two rigid bodies, two-body + J2 + gravity gradient, CVODES) with the sensor noise, "
        "actuator effects and model mismatch of the scenario's [closed_loop] table. Writes "
        "the run log (steps.csv, events.jsonl, snapshot.npz, manifest.json), summary.json "
        "and PNG plots into --out, prints progress lines and a summary. Exit status 0 when "
        "docked (the [closed_loop.success] criteria held on the truth for the dwell time), 1 "
        "when not (timed out, safety abort), 2 on bad input, 3 on a solver failure, 4 when "
        "--out cannot be written or holds another kind of output.",
    ),
    "track": (
        "solve the docking OCP, then track its reference with the SE(3) tracker in closed loop",
        "Solve the docking scenario's OCP (with [closed_loop.track] ocp_limit_fraction of the "
        "actuator limits), then fly its reference in closed loop on the truth plant with the "
        "geometric SE(3) tracker; the tracker sees only the noisy relative measurement and "
        "the target's Keplerian orbit, from which it rebuilds the chaser's inertial state. "
        "After the reference ends it holds the docked pose on the measured target. Same "
        "outputs and exit status as arpo nmpc (3 when the OCP does not converge).",
    ),
}


def _add_closed_loop(sub: argparse._SubParsersAction[_Parser], mode: str) -> None:
    short, long = _CLOSED_LOOP_TEXT[mode]
    p = sub.add_parser(mode, help=short, description=long)
    p.add_argument("scenario", help="docking scenario: "
                   + _SCENARIO_HELP.format(example="docking_tumbling"))  # fmt: skip
    p.add_argument("--out", required=True, metavar="DIR", help="run folder (created)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="simulated time limit in s (default: [closed_loop] duration_s)")
    p.add_argument("--seed", type=int, default=None, metavar="N",
                   help="sensor-noise seed (default: [closed_loop.sensors] seed)")
    if mode == "nmpc":
        p.add_argument("--mode", choices=("rti", "sqp", "ipopt"), default=None,
                       help="NMPC solve per sample (default: [closed_loop.nmpc] mode)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
    p.add_argument("--compare-optimal", action="store_true", default=None,
                   help="after a docked run, solve the open-loop minimum-fuel docking from the "
                   "same start in the achieved time and report the delta-v ratio "
                   "(default: [closed_loop] compare_optimal)")

    def run(args: argparse.Namespace) -> int:
        from pathlib import Path

        from guidance.apps.missions.run import run_closed_loop_scenario
        from guidance.scenario import load_scenario
        from guidance.scenario.closed_loop import with_closed_loop_values
        from guidance.scenario.shipped import resolve_scenario

        _number(args.duration, "--duration", "s", 0.0, 1e6)
        _integer(args.seed, "--seed", 0, 2**63 - 1)
        scenario = load_scenario(resolve_scenario(args.scenario))
        if getattr(args, "mode", None) is not None:
            scenario = with_closed_loop_values(scenario, {"nmpc.mode": args.mode})
        outcome = run_closed_loop_scenario(
            scenario, Path(args.out), mode, seed=args.seed,
            progress=not args.no_progress, t_final_s=args.duration,
            compare_optimal=args.compare_optimal,
        )  # fmt: skip
        if not args.no_plots:
            from guidance.apps.missions.plots import plot_mission

            for png in plot_mission(outcome).values():
                print(f"[plots] wrote {png}")
        print(outcome.summary_text())
        print(outcome.fault_line())
        return outcome.exit_code

    p.set_defaults(handler=run)


def build_parser() -> argparse.ArgumentParser:
    """Return the ``arpo`` argument parser with all subcommands."""
    parser = _Parser(
        prog="arpo",
        description="Rendezvous and proximity operations toolkit: models, optimal control, "
        "guidance.",
        epilog="exit status of every command: "
        + "; ".join(f"{code} {text}" for code, text in EXIT_CODES.items())
        + ". Every failure is one line on stderr; --debug shows the traceback.",
    )
    parser.add_argument("--version", action="version", version=f"arpo {__version__}")
    parser.add_argument("--debug", action="store_true", help="show full tracebacks on errors")
    sub = parser.add_subparsers(title="commands", dest="command", metavar="COMMAND")
    # Listed in the order a newcomer uses them: solve, fly, look, scale up, check.
    _add_solve(sub)
    _add_export(sub)
    _add_closed_loop(sub, "nmpc")
    _add_closed_loop(sub, "track")
    _add_animate(sub)
    _add_campaign(sub)
    _add_simulate(sub)
    _add_validate(sub)
    _add_bridge(sub)
    add_examples_parser(sub)
    add_schema_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``arpo`` command; returns the process exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handler: Handler | None = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 2
    try:
        return handler(args)
    except KeyboardInterrupt:
        print("arpo: interrupted", file=sys.stderr)
        return 130
    except (ArpoError, OSError, UnicodeError) as exc:
        if args.debug:
            raise
        print(f"arpo {args.command}: error: {_one_line(_describe(exc))}", file=sys.stderr)
        return exit_code_of(exc)
    except Exception as exc:  # a bug: still one line; the traceback on request
        if args.debug:
            raise
        print(f"arpo {args.command}: internal error: {type(exc).__name__}: "
              f"{_one_line(str(exc))} (a bug of the toolkit; run again with --debug for the "
              "traceback and report it)", file=sys.stderr)
        return EXIT_INTERNAL


def exit_code_of(exc: BaseException) -> int:
    """The exit status (:data:`EXIT_CODES`) of a failure ``exc``."""
    if isinstance(exc, (OutputFolderError, ExportFormatError, OSError, UnicodeError)):
        return EXIT_IO
    if isinstance(exc, SolverError):
        return EXIT_SOLVER
    return EXIT_INPUT


def _describe(exc: BaseException) -> str:
    """The message of ``exc``; an ``OSError`` as ``path: reason`` (no errno noise)."""
    if isinstance(exc, OSError) and exc.strerror:
        where = f"{exc.filename}: " if exc.filename else ""
        return f"{where}{exc.strerror}"
    return str(exc) or type(exc).__name__


def _output_file(path: object, option: str) -> None:
    """Refuse an output FILE path that is a folder or lies in a folder that cannot be
    made or written, before any work is done."""
    import os
    from pathlib import Path

    p = Path(str(path))
    if p.is_dir():
        raise OutputFolderError(f"{option} {p}: is a folder; give a file name (e.g. "
                                f"{p / 'out'}{p.suffix})")
    parent = p.parent
    probe = parent
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise OutputFolderError(f"{option} {p}: {probe} is a file, not a folder; give a path "
                                "in a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OutputFolderError(f"{option} {p}: {probe} is not writable; give a path in a "
                                "folder you can write")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
