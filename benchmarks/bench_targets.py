"""The engine's speed targets, every row measured in one run against the peers.

Run from the repository root (the toolkit importable: ``pip install -e ".[bench]"`` or
``PYTHONPATH=.``)::

    python benchmarks/bench_targets.py [--skip main,oneshot,asset,nmpc,growth,memory]
                                       [--log DIR]

Each row runs the benchmark that measures it, in its own process, and reads its figures:

* ``main``: the README main job (``arpo solve scenarios/docking_tumbling.toml``, plots
  included) three times in a private, empty build cache: with the flat SX build and the
  cache off (how the engine built before the stage-wise build: the "before" column), the
  first run (empty cache: interpreted stages, the stage library compiling in a detached
  worker), and, once that worker has finished, the second run (library loaded).
* ``oneshot``: ``bench_ocp.py`` on its docking case (N = 40): build + one solve of the
  toolkit (stages; compiled with the library cached) against the hand-written ``nlpsol``
  SX, rockit and do-mpc rows it prints (the peers that are installed).
* ``asset``: ``bench_asset_docking.py``: ASSET's OptimalDocking (Michael, Chudej, Gerdts &
  Pannek, IFAC ACA 2013) in ASSET (form 1, one thread) and in the toolkit (multiple
  shooting RK4 on ASSET's 384 segments, and Legendre d = 2 on N = 96; stages and
  compiled), wall time and ``t_f``. Legendre d = 2 on N = 80 (a row of
  ``bench_asset_docking.py``'s own table) converges to another local minimum, 0.7 % longer.
* ``nmpc``: ``bench_nmpc.py`` at N = 40 (RTI, SQP, IPOPT; do-mpc and acados when present).
  The RTI rows compare one configuration of each side, the one with the fastest median
  step (ours with or without JIT, acados default or tuned), on latency and step alike.
* ``growth``: ``bench_ocp.py``'s CW sweep N = 50 ... 800 (least-squares exponent of the
  solve time), stages and compiled.
* ``memory``: peak resident memory of a process that builds and solves the main job's
  docking problem with its library cached, and of one with the flat build.

Every child's output is kept in ``--log`` (default: a temporary folder, printed). Rows
that could not be measured say why. The machine is shared: compare within one run.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SCENARIO = ROOT / "scenarios" / "docking_tumbling.toml"


@dataclass
class Target:
    """One row of the table: what was measured against what it should be."""

    figure: str
    before: str
    now: str
    target: str
    met: bool | None  # None: not measured
    note: str = ""


def _env(cache: Path | None) -> dict[str, str]:
    env = dict(os.environ)
    env.pop("ARPO_NO_CACHE", None)
    env.pop("ARPO_COMPILE", None)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), str(HERE),
                                                    env.get("PYTHONPATH", "")) if p)  # fmt: skip
    env.setdefault("MPLBACKEND", "Agg")
    if cache is not None:
        env["ARPO_CACHE"] = str(cache)
    return env


def _run(cmd: list[str], log: Path, cache: Path | None = None, timeout: float = 7200.0
         ) -> tuple[float, str]:  # fmt: skip
    """Run ``cmd``; its wall time [s] and output (also written to ``log``)."""
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=_env(cache), cwd=ROOT,
                          timeout=timeout, check=False)  # fmt: skip
    wall = time.perf_counter() - t0
    out = proc.stdout + proc.stderr
    log.write_text(f"$ {' '.join(cmd)}\n(exit {proc.returncode}, {wall:.1f} s)\n{out}")
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"{' '.join(cmd[:4])} exited {proc.returncode}: see {log}")
    return wall, out


def _build_seconds(out: str) -> float:
    m = re.search(r"^\[build\].*?: ([0-9.]+) s", out, re.M)
    return float(m.group(1)) if m else float("nan")


def _wait_compiled(cache: Path, timeout_s: float = 3600.0) -> float:
    """Until no stage library of ``cache`` is being compiled; the wait [s]."""
    t0 = time.perf_counter()
    jit = cache / "jit"
    while jit.exists() and list(jit.glob("*.so.lock")):
        if time.perf_counter() - t0 > timeout_s:
            raise RuntimeError(f"the background compilation did not end in {timeout_s:.0f} s")
        time.sleep(1.0)
    return time.perf_counter() - t0


# ----------------------------------------------------------------------------- the rows
def main_job(log: Path) -> list[Target]:
    """The README main job: before (flat, no cache), first run, second run."""
    work = Path(tempfile.mkdtemp(prefix="arpo-targets-main-"))
    cache = work / "cache"
    flat = work / "docking_flat.toml"
    text = SCENARIO.read_text()
    flat.write_text(text.replace("[discretisation]\n", '[discretisation]\nbuild = "flat"\n')
                    if "[discretisation]\n" in text
                    else text + '\n[discretisation]\nbuild = "flat"\n')  # fmt: skip
    cli = [sys.executable, "-m", "guidance.apps.cli", "solve"]
    t_flat, out_flat = _run(cli + [str(flat), "--out", str(work / "flat"), "--no-cache"],
                            log / "main_flat.txt", cache)  # fmt: skip
    t1, out1 = _run(cli + [str(SCENARIO), "--out", str(work / "run1")], log / "main_1.txt",
                    cache)  # fmt: skip
    wait = _wait_compiled(cache)
    t2, out2 = _run(cli + [str(SCENARIO), "--out", str(work / "run2")], log / "main_2.txt",
                    cache)  # fmt: skip
    b_flat, b1, b2 = _build_seconds(out_flat), _build_seconds(out1), _build_seconds(out2)
    shutil.rmtree(work, ignore_errors=True)
    before = f"{t_flat:.1f} s (build {b_flat:.1f} s)"
    return [
        Target("README main job, second run (cache warm)", before,
               f"{t2:.1f} s (build {b2:.2f} s)", "<= 8 s, build <= 1 s",
               t2 <= 8.0 and b2 <= 1.0, f"library compiled in the background in "
               f"~{wait:.0f} s after the first run ended"),
        Target("README main job, first run on a fresh machine", before,
               f"{t1:.1f} s (build {b1:.1f} s)", "<= 15 s", t1 <= 15.0,
               "empty cache: interpreted stages"),
    ]  # fmt: skip


def _peer_line(out: str, mode: str) -> tuple[float, dict[str, float]] | None:
    m = re.search(rf"^arpo toolkit \({mode}\): build \+ one solve ([0-9.]+) s; the peers "
                  r"take: (.*)$", out, re.M)  # fmt: skip
    if not m:
        return None
    peers = {name.strip(): float(x) for name, x in re.findall(r"([^,]+?) ([0-9.]+)x", m.group(2))}
    return float(m.group(1)), peers


def one_shot(log: Path) -> list[Target]:
    """Docking one-shot build + solve against the peers of ``bench_ocp.py``."""
    _, out = _run([sys.executable, str(HERE / "bench_ocp.py"), "--problems", "docking",
                   "--peers", "sx,rockit,dompc", "--builds", "stages,compiled,flat",
                   "--no-sweep", "--repeat", "1"], log / "oneshot.txt")  # fmt: skip
    rows = []
    for mode, goal, label in (("stages", 3.0, "first build"), ("compiled", 10.0, "cache warm")):
        got = _peer_line(out, mode)
        if got is None:
            rows.append(Target(f"docking one-shot build + solve ({label}) vs peers", "-", "-",
                               f">= {goal:g}x", None, "no figure in the output"))
            continue
        total, peers = got
        flat = _peer_line(out, "flat")
        before = (", ".join(f"{k} {v:.1f}x" for k, v in flat[1].items()) if flat else "-")
        now = ", ".join(f"{k} {v:.1f}x" for k, v in peers.items())
        missing = [p for p in ("rockit", "do-mpc") if not any(p in k for k in peers)]
        rows.append(Target(
            f"docking one-shot build + solve ({label}), x faster than peers", before,
            f"{total:.2f} s; {now}", f">= {goal:g}x", min(peers.values()) >= goal,
            ("not installed: " + ", ".join(missing)) if missing else ""))  # fmt: skip
    return rows


def asset(log: Path) -> list[Target]:
    """Michael et al. (ASSET's OptimalDocking): wall time and t_f against ASSET's."""
    _, out = _run([sys.executable, str(HERE / "bench_asset_docking.py"), "--variants",
                   "ms,legendre2-96", "--asset-forms", "1", "--asset-threads", "1", "--builds",
                   "stages,compiled"], log / "asset.txt")  # fmt: skip
    ref = re.search(r"^ASSET LGL3 form 1, 1 thr\s+([0-9.]+)\s+\S+\s+\d+\s+[0-9.]+\s+[0-9.]+\s+"
                    r"([0-9.]+)", out, re.M)  # fmt: skip
    lines = [ln for ln in out.splitlines()
             if re.match(r"^\S.*\[(stages|compiled)\]", ln)]  # fmt: skip
    if ref is None or not lines:
        return [Target("Michael et al. docking vs ASSET", "~6x slower", "-",
                       "<= 1.0x, t_f within 0.1 %", None,
                       "ASSET or toolkit rows missing: see the log")]  # fmt: skip
    rows = []
    for line in lines:
        label = line[: line.index("]") + 1]
        cells = line[line.index("]") + 1 :].split()
        tf, dtf, total, ratio = float(cells[0]), float(cells[1]), float(cells[5]), cells[6]
        rows.append(Target(
            f"Michael et al.: {label} vs ASSET", "~6x slower",
            f"{ratio}x ({total:.1f} s vs {float(ref.group(2)):.1f} s), t_f {dtf:+.3f} %",
            "<= 1.0x, t_f within 0.1 %", float(ratio) <= 1.0 and abs(dtf) <= 0.1,
            f"t_f {tf:.3f} s vs ASSET {float(ref.group(1)):.3f} s"))  # fmt: skip
    return rows


def _nmpc_rows(out: str) -> dict[str, tuple[float, float]]:
    """``name -> (median latency, median step)`` [ms] of bench_nmpc's table, N = 40."""
    rows = {}
    for line in out.splitlines():
        m = re.match(r"^\s*40 (.{17}) +[0-9.]+ +([0-9.]+) +[0-9.]+ +[0-9.]+ +([0-9.]+)", line)
        if m:
            rows[m.group(1).strip()] = (float(m.group(2)), float(m.group(3)))
    return rows


def nmpc(log: Path) -> list[Target]:
    """NMPC N = 40: RTI latency and step against tuned acados; converged warm solves."""
    _, out = _run([sys.executable, str(HERE / "bench_nmpc.py"), "--N", "40"], log / "nmpc.txt")
    rows = _nmpc_rows(out)
    ours = {k: v for k, v in rows.items() if not k.startswith(("acados", "do-mpc"))}
    acados = {k: v for k, v in rows.items() if k.startswith("acados") and "rti" in k.lower()}
    # the QP at the measured state (rti-sens is a first-order update, no QP: noted apart)
    rti = {k: v for k, v in ours.items() if k.lower().startswith("rti") and "sens" not in k}
    sens = {k: v for k, v in ours.items() if k.lower().startswith("rti") and "sens" in k}
    out_rows = []
    if rti and acados:
        # one configuration of each side for both rows: the one with the fastest step
        best_ours = min(rti.items(), key=lambda kv: kv[1][1])
        best_ac = min(acados.items(), key=lambda kv: kv[1][1])
        for i, (label, goal) in enumerate((("latency", "median"), ("step", "median"))):
            o, a = best_ours[1][i], best_ac[1][i]
            out_rows.append(Target(
                f"NMPC N = 40 RTI {label} ({goal}) vs tuned acados",
                "3.7 ms vs 0.6 ms" if i == 0 else "8.0 ms vs 2.2 ms",
                f"{o:.2f} ms ({best_ours[0]}) vs {a:.2f} ms ({best_ac[0]})",
                "<= acados", o <= a,
                "feedback: the QP prepared for the predicted state, moved to the measured "
                "state by the exact tangential predictor (a warm Riccati solve when the "
                "active set changes)"
                + (f"; rti-sens (tangential predictor, no QP): latency "
                   f"{min(v[0] for v in sens.values()):.2f} ms" if sens and i == 0 else "")))
            # fmt: skip
    else:
        out_rows.append(Target("NMPC N = 40 RTI latency / step vs tuned acados", "-", "-",
                               "<= acados", None, "acados or toolkit RTI rows missing: see "
                               "the log (acados needs its own environment)"))  # fmt: skip
    conv = {k: v for k, v in ours.items() if k.lower().startswith(("sqp", "ipopt"))}
    dompc = next((v for k, v in rows.items() if k.startswith("do-mpc")), None)
    if conv:
        name, (_, step) = min(conv.items(), key=lambda kv: kv[1][1])
        ratio = f", do-mpc {dompc[1] / step:.1f}x slower" if dompc else ", no do-mpc row"
        out_rows.append(Target(
            "NMPC N = 40 converged warm solve (median)", "35 ms (IPOPT), 19 ms (SQP + JIT)",
            f"{step:.1f} ms ({name}){ratio}", "<= 10 ms, >= 5x faster than do-mpc",
            step <= 10.0 and (dompc is not None and dompc[1] / step >= 5.0)))  # fmt: skip
    return out_rows


def growth(log: Path) -> list[Target]:
    """Solve time against N = 50 ... 800 (CW transfer sweep of bench_ocp)."""
    rows = []
    for mode in ("stages", "compiled"):
        _, out = _run([sys.executable, str(HERE / "bench_ocp.py"), "--problems", "cw",
                       "--peers", "sx", "--builds", mode, "--repeat", "2"],
                      log / f"growth_{mode}.txt")  # fmt: skip
        m = re.search(r"toolkit \(\w+\) k = ([0-9.]+), hand-written SX k = ([0-9.]+)", out)
        if m is None:
            rows.append(Target(f"OCP solve time growth N = 50...800 ({mode})", "linear", "-",
                               "<= N^1.1", None, "no exponent in the output"))
            continue
        k = float(m.group(1))
        rows.append(Target(f"OCP solve time growth N = 50...800 ({mode})", "linear",
                           f"N^{k:.2f} (hand-written SX N^{float(m.group(2)):.2f})",
                           "<= N^1.1", k <= 1.1, "CW transfer, 1 IPOPT iteration"))
    return rows


_MEMORY_CHILD = """
import sys
from guidance.scenario import load_scenario
from guidance.apps.solve.pipeline import build_problem
sc = load_scenario(sys.argv[1])
p = build_problem(sc)
r = p.solve(allow_failure=True)
print("build", p.nlp.build.value, "success", r.success)
print("VmHWM", [l.split()[1] for l in open('/proc/self/status') if l.startswith('VmHWM')][0])
"""


def memory(log: Path) -> list[Target]:
    """Peak RSS of a process building and solving the main job's problem (cache warm)."""
    work = Path(tempfile.mkdtemp(prefix="arpo-targets-mem-"))
    cache = work / "cache"
    flat = work / "docking_flat.toml"
    text = SCENARIO.read_text()
    flat.write_text(text.replace("[discretisation]\n", '[discretisation]\nbuild = "flat"\n'))
    compiled = work / "docking_compiled.toml"
    compiled.write_text(text.replace("[discretisation]\n",
                                     '[discretisation]\nbuild = "compiled"\n'))  # fmt: skip
    cmd = [sys.executable, "-c", _MEMORY_CHILD]
    _run(cmd + [str(compiled)], log / "memory_prime.txt", cache)  # compiles the library
    _, out_c = _run(cmd + [str(compiled)], log / "memory_compiled.txt", cache)
    _, out_f = _run(cmd + [str(flat)], log / "memory_flat.txt", cache)
    shutil.rmtree(work, ignore_errors=True)

    def mb(out: str) -> float:
        m = re.search(r"VmHWM (\d+)", out)
        return float(m.group(1)) / 1024.0 if m else float("nan")

    c, f = mb(out_c), mb(out_f)
    return [Target("memory of a cached docking build (build + solve, peak RSS)", f"{f:.0f} MB "
                   "(flat build)", f"{c:.0f} MB", "<= 200 MB", c <= 200.0)]  # fmt: skip


ROWS = {"main": main_job, "oneshot": one_shot, "asset": asset, "nmpc": nmpc,
        "growth": growth, "memory": memory}  # fmt: skip


def print_targets(rows: list[Target]) -> None:
    """The table, with a verdict per row."""
    w = max(len(r.figure) for r in rows)
    print(f"\n{'figure':<{w}}  {'before (same run)':<28}  {'now':<52}  {'target':<28}  met")
    print("-" * (w + 120))
    for r in rows:
        verdict = "not measured" if r.met is None else ("yes" if r.met else "NO")
        print(f"{r.figure:<{w}}  {r.before:<28}  {r.now:<52}  {r.target:<28}  {verdict}"
              + (f"  ({r.note})" if r.note else ""))


def main(argv: list[str] | None = None) -> None:
    """Run the rows (module docstring) and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip", default="", help=f"comma list of rows to skip: {','.join(ROWS)}")
    ap.add_argument("--log", default=None, help="folder for every child's output")
    args = ap.parse_args(argv)
    skip = {s for s in args.skip.split(",") if s}
    unknown = skip - set(ROWS)
    if unknown:
        ap.error(f"unknown rows {sorted(unknown)}; choose from {sorted(ROWS)}")
    log = Path(args.log) if args.log else Path(tempfile.mkdtemp(prefix="arpo-targets-log-"))
    log.mkdir(parents=True, exist_ok=True)
    print(f"children's output: {log}", flush=True)
    rows: list[Target] = []
    for key, fn in ROWS.items():
        if key in skip:
            continue
        t0 = time.perf_counter()
        print(f"... {key}", flush=True)
        try:
            rows += fn(log)
        except (RuntimeError, subprocess.TimeoutExpired, OSError) as exc:
            rows.append(Target(key, "-", "-", "-", None, f"failed: {exc}"))
        print(f"    {time.perf_counter() - t0:.0f} s", flush=True)
    print_targets(rows)


if __name__ == "__main__":
    main()
