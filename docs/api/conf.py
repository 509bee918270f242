"""Sphinx configuration of the crane_ocp API reference (autodoc + numpydoc).

Build with ``sphinx-build -W -b html docs/api docs/api/_build``. One page per public module
is generated into ``docs/api/modules/`` at every build (not committed): each page documents
the names of the module's ``__all__`` that it owns and links the ones it re-exports, so every
object is described exactly once.
"""

from __future__ import annotations

import importlib
import inspect
import os
import pkgutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))
os.environ.setdefault("MPLBACKEND", "Agg")

import crane_ocp  # noqa: E402

project = "crane_ocp"
author = "crane_ocp authors"
release = version = crane_ocp.__version__
extensions = ["sphinx.ext.autodoc", "numpydoc"]
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path: list[str] = []
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
# numpydoc renders the sections of the docstrings; class members come from autodoc.
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True

PACKAGE = "crane_ocp"
PAGES = HERE / "modules"


def public_modules() -> list[str]:
    """Dotted names of the public modules (no underscore in any part), package first."""
    names = [PACKAGE]
    for info in pkgutil.walk_packages(crane_ocp.__path__, prefix=PACKAGE + "."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return names


def _owners(modules: list[str]) -> dict[int, str]:
    """Which module documents each exported object: the module that defines it when that one
    exports it, else the deepest public module exporting it (the facade last)."""
    exporters: dict[int, list[str]] = {}
    defined_in: dict[int, str | None] = {}
    for name in modules:
        module = importlib.import_module(name)
        for attr in dict.fromkeys(getattr(module, "__all__", ())):
            obj = getattr(module, attr)
            exporters.setdefault(id(obj), []).append(name)
            routine = inspect.isclass(obj) or inspect.isfunction(obj)
            defined_in[id(obj)] = getattr(obj, "__module__", None) if routine else None
    owners = {}
    for key, names in exporters.items():
        defined = defined_in[key]
        owners[key] = defined if defined in names else max(names, key=lambda n: n.count("."))
    return owners


def _page(name: str, owners: dict[int, str]) -> str:
    module = importlib.import_module(name)
    lines = [name, "=" * len(name), "", f".. automodule:: {name}", "   :no-members:", ""]
    exported = list(dict.fromkeys(getattr(module, "__all__", ())))
    own = [a for a in exported if owners.get(id(getattr(module, a))) == name]
    others = [a for a in exported if a not in own]
    for attr in own:
        obj = getattr(module, attr)
        if inspect.isclass(obj):
            lines += [f".. autoclass:: {name}.{attr}", "   :members:", ""]
        elif callable(obj):
            lines += [f".. autofunction:: {name}.{attr}", ""]
        else:
            lines += [f".. autodata:: {name}.{attr}", "   :no-value:", ""]
    if others:
        lines += ["Also available here (documented where they are defined):", ""]
        for attr in others:
            owner = owners[id(getattr(module, attr))]
            lines.append(f"- :obj:`{attr} <{owner}.{attr}>` (:mod:`{owner}`)")
        lines.append("")
    return "\n".join(lines)


def generate_pages() -> None:
    """Write one page per public module into ``modules/`` (only files whose text changed)."""
    modules = public_modules()
    owners = _owners(modules)
    PAGES.mkdir(exist_ok=True)
    wanted = {f"{name}.rst": _page(name, owners) for name in modules}
    for stale in PAGES.glob("*.rst"):
        if stale.name not in wanted:
            stale.unlink()
    for filename, text in wanted.items():
        path = PAGES / filename
        if not path.exists() or path.read_text() != text:
            path.write_text(text)


generate_pages()
