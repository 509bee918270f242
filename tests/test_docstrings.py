"""Every public callable has a numpydoc docstring that documents all of its parameters.

The public API is ``crane_ocp.__all__`` plus the ``__all__`` of every public module (no
underscore in its dotted name). Docstrings are parsed with :mod:`numpydoc.docscrape` (a
warning, e.g. an unknown section, fails the test).

- A function must have a docstring whose ``Parameters`` section names every parameter of its
  signature: ``self``/``cls`` excluded, ``*args``/``**kwargs`` documented as ``*args`` or
  ``args``, parameters starting with an underscore private.
- A class must have a docstring; the parameters of its constructor (when the package defines
  it) are documented in the class docstring or in ``__init__``'s; each public method it
  defines is checked like a function. A dataclass's fields also count as documented when
  listed under ``Attributes``, inherited fields in the docstring of the base dataclass.
- One line ``a, b : float`` documents both ``a`` and ``b``.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import inspect
import pkgutil
import warnings
from collections.abc import Callable, Iterator

import pytest

numpydoc_docscrape = pytest.importorskip("numpydoc.docscrape")

import crane_ocp  # noqa: E402

PACKAGE = "crane_ocp"


def public_modules() -> list[str]:
    """Dotted names of every public module of the package, the package itself first."""
    names = [PACKAGE]
    for info in pkgutil.walk_packages(crane_ocp.__path__, prefix=PACKAGE + "."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        names.append(info.name)
    return names


def public_objects() -> dict[str, object]:
    """``{defining module.qualname: object}`` of the classes and functions of the package
    exported by any public module's ``__all__`` (each object once)."""
    found: dict[str, object] = {}
    seen: set[int] = set()
    for module_name in public_modules():
        module = importlib.import_module(module_name)
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if not (inspect.isclass(obj) or inspect.isfunction(obj)) or id(obj) in seen:
                continue
            if not getattr(obj, "__module__", "").startswith(PACKAGE):
                continue
            seen.add(id(obj))
            found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return found


def _documented(sections: list) -> set[str]:
    """Names documented by a numpydoc ``Parameters``/``Attributes`` list."""
    names: set[str] = set()
    for parameter in sections:
        for name in parameter.name.split(","):
            name = name.strip().lstrip("*")
            if name:
                names.add(name)
    return names


def _parse(doc: str) -> numpydoc_docscrape.NumpyDocString:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpydoc warns on unknown sections: fail on them
        return numpydoc_docscrape.NumpyDocString(doc)


def _signature_names(func: Callable[..., object]) -> list[str]:
    try:
        signature = inspect.signature(func)
    except (TypeError, ValueError):
        return []
    names = list(signature.parameters)
    if names and names[0] in {"self", "cls"}:
        names = names[1:]
    return [n for n in names if not n.startswith("_")]  # private parameters are not API


def _public_methods(cls: type) -> Iterator[tuple[str, Callable[..., object]]]:
    for name, raw in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(raw, (staticmethod, classmethod)):
            yield name, raw.__func__
        elif inspect.isfunction(raw):
            yield name, raw


def _check_function(qualname: str, func: Callable[..., object], problems: list[str]) -> None:
    doc = inspect.getdoc(func)
    if not doc:
        problems.append(f"{qualname}: no docstring")
        return
    names = _signature_names(func)
    if not names:
        return
    try:
        parsed = _parse(doc)
    except Exception as error:  # noqa: BLE001 - report, keep going
        problems.append(f"{qualname}: docstring does not parse ({error})")
        return
    missing = [n for n in names if n not in _documented(parsed["Parameters"])]
    if missing:
        problems.append(f"{qualname}: parameters not documented: {', '.join(missing)}")


def _check_class(qualname: str, cls: type, problems: list[str]) -> None:
    doc = inspect.getdoc(cls) if cls.__doc__ else None
    if not cls.__doc__ or (dataclasses.is_dataclass(cls) and cls.__doc__.startswith(
            cls.__name__ + "(")):
        problems.append(f"{qualname}: no docstring")
        doc = None
    init = getattr(cls, "__init__", None)
    if issubclass(cls, enum.Enum):
        init_names: list[str] = []  # members are looked up, not constructed
    elif dataclasses.is_dataclass(cls) or getattr(init, "__module__", "").startswith(PACKAGE):
        init_names = _signature_names(init)  # type: ignore[arg-type]
    else:
        init_names = []  # object's or a third-party constructor
    if doc is not None and init_names:
        try:
            parsed = _parse(doc)
        except Exception as error:  # noqa: BLE001
            problems.append(f"{qualname}: docstring does not parse ({error})")
        else:
            documented = _documented(parsed["Parameters"])
            if dataclasses.is_dataclass(cls):
                documented |= _documented(parsed["Attributes"])
                for base in cls.__mro__[1:]:  # inherited fields, documented by their class
                    if dataclasses.is_dataclass(base) and base.__doc__:
                        inherited = _parse(inspect.getdoc(base) or "")
                        documented |= _documented(inherited["Parameters"])
                        documented |= _documented(inherited["Attributes"])
            init_doc = inspect.getdoc(vars(cls).get("__init__")) if "__init__" in vars(
                cls) else None
            if init_doc:
                documented |= _documented(_parse(init_doc)["Parameters"])
            missing = [n for n in init_names if n not in documented]
            if missing:
                problems.append(f"{qualname}: parameters not documented: {', '.join(missing)}")
    for name, method in _public_methods(cls):
        _check_function(f"{qualname}.{name}", method, problems)


def _documented_pair(a: float, b: float, *args: float, **kwargs: float) -> None:
    """Both documented on one line.

    Parameters
    ----------
    a, b : float
        Lengths (m).
    *args, **kwargs : float
        More lengths (m).
    """


def _missing_one(a: float, b: float) -> None:
    """Only ``a`` documented.

    Parameters
    ----------
    a : float
        Length (m).
    """


def _undocumented(a: float) -> None:
    pass


def test_checker_reports_missing_parameters_and_docstrings() -> None:
    problems: list[str] = []
    _check_function("pair", _documented_pair, problems)
    assert problems == []
    _check_function("missing", _missing_one, problems)
    _check_function("bare", _undocumented, problems)
    assert problems == ["missing: parameters not documented: b", "bare: no docstring"]


def test_public_modules_are_found() -> None:
    modules = public_modules()
    assert "crane_ocp.problems.crane3d.spec" in modules
    assert not [m for m in modules if "._" in m]


def test_every_public_callable_documents_its_parameters() -> None:
    problems: list[str] = []
    for qualname, obj in public_objects().items():
        if inspect.isclass(obj):
            _check_class(qualname, obj, problems)
        else:
            _check_function(qualname, obj, problems)  # type: ignore[arg-type]
    assert not problems, f"{len(problems)} docstring problems:\n" + "\n".join(problems)
