"""The notebooks in ``notebooks/``: committed without outputs, and executed top to bottom.

Each notebook is run with nbclient in a fresh ``python3`` kernel started from the running
interpreter (so the kernel sees the same environment as the tests), from the
``notebooks/`` folder, with the headless matplotlib backend ``Agg`` and the repository root
first on ``PYTHONPATH`` (the notebooks exercise this checkout's packages). A cell that
raises fails the test and names the cell. The notebooks hold their own physics checks
(printed figures such as conservation errors, fitted slopes); this test makes sure they
still run, so the figures quoted in their text stay true.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import nbformat
import pytest
from ipykernel.kernelspec import write_kernel_spec
from jupyter_client.kernelspec import KernelSpecManager
from jupyter_client.manager import KernelManager
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS_DIR = ROOT / "notebooks"
NOTEBOOKS = sorted(NOTEBOOKS_DIR.glob("*.ipynb"))
#: Per-cell time limit [s]. 01_dynamics runs in ~3 s in all (kernel start included), so
#: the execution test is not marked slow; mark a notebook's case slow if it exceeds ~10 s.
CELL_TIMEOUT_S = 120
#: Notebooks whose execution takes more than ~10 s here (marked slow; CI still runs them).
SLOW_NOTEBOOKS = frozenset({
    "02_vscmg.ipynb", "03_rendezvous_ocp.ipynb", "04_nmpc_closed_loop.ipynb",
    "06_monte_carlo.ipynb", "08_phases_refinement.ipynb",
})


def _ids(paths: list[Path]) -> list[str]:
    return [p.name for p in paths]


def test_notebooks_exist_and_are_listed() -> None:
    """Every notebook is described in ``notebooks/README.md`` (and there is at least one)."""
    assert NOTEBOOKS, f"no notebooks found in {NOTEBOOKS_DIR}"
    readme = (NOTEBOOKS_DIR / "README.md").read_text(encoding="utf-8")
    missing = [p.name for p in NOTEBOOKS if p.name not in readme]
    assert not missing, f"notebooks not described in notebooks/README.md: {missing}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=_ids(NOTEBOOKS))
def test_notebook_is_committed_without_outputs(path: Path) -> None:
    """Notebooks are stored clean: valid nbformat 4, no outputs, no execution counts,
    the ``python3`` kernel (outputs belong to a run, not to the source)."""
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    assert nb.metadata.get("kernelspec", {}).get("name") == "python3"
    dirty = [
        i
        for i, cell in enumerate(nb.cells)
        if cell.cell_type == "code" and (cell.outputs or cell.execution_count is not None)
    ]
    assert not dirty, (
        f"{path.name}: code cells {dirty} have outputs or execution counts; clear them "
        "before committing (e.g. jupyter nbconvert --clear-output --inplace)"
    )
    assert any(c.cell_type == "markdown" for c in nb.cells)
    assert any(c.cell_type == "code" for c in nb.cells)


@pytest.fixture(scope="module")
def kernel_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A ``python3`` kernelspec whose argv is this interpreter (``sys.executable``)."""
    kernels = tmp_path_factory.mktemp("kernels")
    write_kernel_spec(kernels / "python3")
    return kernels


def _kernel_env() -> dict[str, str]:
    env = dict(os.environ)
    env["MPLBACKEND"] = "Agg"
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p
    )
    env["PYDEVD_DISABLE_FILE_VALIDATION"] = "1"  # quiet debugpy's frozen-modules note
    return env


@pytest.mark.parametrize(
    "path",
    [
        pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW_NOTEBOOKS else p
        for p in NOTEBOOKS
    ],
    ids=_ids(NOTEBOOKS),
)
def test_notebook_executes(path: Path, kernel_dir: Path) -> None:
    """The notebook runs top to bottom without error in a fresh kernel, from notebooks/."""
    nb = nbformat.read(path, as_version=4)
    ksm = KernelSpecManager(kernel_dirs=[str(kernel_dir)], ensure_native_kernel=False)
    spec = ksm.get_kernel_spec("python3")
    assert spec.argv[0] == sys.executable
    km = KernelManager(kernel_name="python3", kernel_spec_manager=ksm)
    client = NotebookClient(
        nb,
        km=km,
        timeout=CELL_TIMEOUT_S,
        startup_timeout=120,
        resources={"metadata": {"path": str(NOTEBOOKS_DIR)}},
    )
    start = time.perf_counter()
    try:
        client.execute(env=_kernel_env())
    except CellExecutionError as exc:
        pytest.fail(f"{path.name} failed while executing a cell:\n{exc}", pytrace=False)
    finally:  # the client does not own km, so it leaves the kernel to us
        if client.kc is not None:
            client.kc.stop_channels()
        if km.has_kernel:
            km.shutdown_kernel()
    elapsed = time.perf_counter() - start
    errors = [
        out
        for cell in nb.cells
        if cell.cell_type == "code"
        for out in cell.outputs
        if out.output_type == "error"
    ]
    assert not errors
    executed = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.execution_count is not None for c in executed)
    print(f"{path.name}: executed {len(executed)} code cells in {elapsed:.1f} s")
