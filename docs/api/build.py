"""Build the API reference of ``dynamics``, ``ocp`` and ``guidance`` from their docstrings.

Usage (from the repository root, with the ``docs`` extra installed)::

    pip install ".[docs]"
    python docs/api/build.py            # writes docs/api/build/index.html
    python docs/api/build.py --out DIR

The reference is rendered by pdoc, which imports every module of the three packages from
this checkout and reads the docstrings as Google-style sections (``Args:``, ``Returns:``,
``Raises:``, ``Attributes:``) over Markdown, the way they are written. Any warning raised
while doing so (a module that fails to import, a type annotation that does not resolve, a
member pdoc cannot document) fails the build: every distinct warning is listed, then the
script exits with status 1. The output folder ``docs/api/build/`` is git-ignored (the
repository ignores every ``build/``).

Why pdoc and not Sphinx autodoc: the docstrings are Markdown with Google sections, which
pdoc renders as written, while Sphinx would parse them as reStructuredText and warn on
constructs that are correct Markdown; pdoc needs no ``conf.py`` nor one stub file per
module to keep in step with the tree (this script lists the modules); and it renders the
whole reference in under twenty seconds of CPU (17 s here for 137 modules).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("dynamics", "ocp", "guidance")
DEFAULT_OUT = Path(__file__).resolve().parent / "build"


def public_modules() -> list[str]:
    """Every public module of the packages (no component starting with ``_``), packages
    first. All are passed to pdoc explicitly: walking from a package alone, pdoc would show
    only the submodules its ``__all__`` names."""
    import importlib
    import pkgutil

    names: list[str] = []
    for package in PACKAGES:
        pkg = importlib.import_module(package)
        names.append(package)
        names += [
            m.name
            for m in pkgutil.walk_packages(pkg.__path__, f"{package}.")
            if not any(part.startswith("_") for part in m.name.split("."))
        ]
    return names


def _point_namedtuple_constructors_at_their_module(names: list[str]) -> None:
    """``collections.namedtuple`` compiles each ``NamedTuple``'s ``__new__`` in a private
    namespace (``__module__ = "namedtuple_<Name>"``), so pdoc cannot find the module whose
    globals resolve its postponed annotations (``from __future__ import annotations``) and
    warns on every field. Give each constructor its class's module; nothing else changes."""
    import importlib
    import inspect

    for name in names:
        try:
            module = importlib.import_module(name)
        except Exception:  # pdoc reports the failed import itself, as a warning
            continue
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ == name and issubclass(cls, tuple) and hasattr(cls, "_fields"):
                cls.__new__.__module__ = name


def build(out: Path) -> list[str]:
    """Render the reference into ``out``; return the warnings raised (empty: success)."""
    from pdoc import doc, render

    sys.path.insert(0, str(ROOT))  # document this checkout, not an installed copy
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        names = public_modules()
        _point_namedtuple_constructors_at_their_module(names)
        render.configure(
            docformat="google",
            footer_text="arpo-toolkit API reference",
            search=True,
            show_source=False,
        )
        # pdoc.pdoc() with these names, but each module exactly once (pdoc's own walk from a
        # package would add its submodules a second time, and warn).
        modules = {name: doc.Module.from_name(name) for name in names}
        for module in modules.values():
            page = out / f"{module.fullname.replace('.', '/')}.html"
            page.parent.mkdir(parents=True, exist_ok=True)
            page.write_text(render.html_module(module, modules), encoding="utf-8")
        (out / "index.html").write_text(render.html_index(modules), encoding="utf-8")
        (out / "search.js").write_text(render.search_index(modules), encoding="utf-8")
    lines = (f"{w.category.__name__}: {w.message} ({w.filename}:{w.lineno})" for w in caught)
    return list(dict.fromkeys(lines))  # each distinct warning once, in order


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    problems = build(args.out)
    elapsed = time.perf_counter() - start
    if problems:
        print(f"api: {len(problems)} warning(s), treated as errors:", file=sys.stderr)
        for line in problems:
            print(f"  {line}", file=sys.stderr)
        return 1
    print(f"api: reference written to {args.out / 'index.html'} in {elapsed:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
