"""Type hints on the public API of `lie`, `mechanics`, `vehicles` and `optimization`: every public function
and method carries a return annotation and an annotation on each parameter (self, cls, *args and
**kwargs excepted), so the coverage cannot regress.

The modules annotate under ``from __future__ import annotations``: the annotations are strings, never
evaluated at runtime, so only their presence is checked here (``__annotations__``). A templated vehicle
(`Boat_`, ...) is checked through its float instantiation, whose methods are those of every scalar type.
"""

import __future__

import functools
import importlib
import inspect
import pkgutil

import pytest
from pydrake.common.cpp_template import TemplateBase

PACKAGES = ("dgmc_drake.lie", "dgmc_drake.mechanics", "dgmc_drake.vehicles", "dgmc_drake.optimization")
DUNDERS = ("__init__", "__call__")
"""The underscore methods that are public API (a constructor's and a callable's arguments)."""


def _modules():
    """Every module of the four packages, the packages' own ``__init__`` included."""
    for package in PACKAGES:
        yield importlib.import_module(package)
        for info in pkgutil.iter_modules(importlib.import_module(package).__path__, package + "."):
            yield importlib.import_module(info.name)


def _ours(obj):
    """Whether ``obj`` (a class or function) is defined in one of the four packages."""
    module = getattr(obj, "__module__", None) or ""
    return any(module == package or module.startswith(package + ".") for package in PACKAGES)


def _as_class(value):
    """A template (`Boat_`) as its float instantiation; other values as they are."""
    return value[float] if isinstance(value, TemplateBase) else value


def _functions_of(value):
    """The functions a value carries as public API: itself for a function, its public methods (and
    properties, and ``__init__``/``__call__``) defined in the four packages for a class, through its MRO."""
    value = _as_class(value)
    if inspect.isclass(value):
        for klass in value.__mro__:
            if not _ours(klass):
                continue
            for name, attribute in vars(klass).items():
                if name.startswith("_") and name not in DUNDERS:
                    continue
                if isinstance(attribute, (staticmethod, classmethod)):
                    attribute = attribute.__func__
                elif isinstance(attribute, property):
                    attribute = attribute.fget
                elif isinstance(attribute, functools.cached_property):
                    attribute = attribute.func
                if inspect.isfunction(attribute) and _ours(attribute):
                    yield f"{klass.__qualname__}.{name}", attribute, True
        return
    function = inspect.unwrap(value) if callable(value) else value
    if inspect.isfunction(function) and _ours(function):
        yield function.__qualname__, function, False


def _missing(function, method):
    """The parameters of ``function`` without an annotation, and "return" if it has no return annotation."""
    annotations = function.__annotations__
    missing = []
    for index, parameter in enumerate(inspect.signature(function).parameters.values()):
        if parameter.kind in (parameter.VAR_POSITIONAL, parameter.VAR_KEYWORD):
            continue
        if method and index == 0 and parameter.name in ("self", "cls"):
            continue
        if parameter.name not in annotations:
            missing.append(parameter.name)
    if "return" not in annotations:
        missing.append("return")
    return missing


def _report(functions):
    return [
        f"{name}: {', '.join(missing)}"
        for name, function, method in functions
        if (missing := _missing(function, method))
    ]


@pytest.mark.parametrize("package", PACKAGES)
def test_exported_names_are_annotated(package):
    """The names of the package's ``__all__``: the functions, and the classes' public methods."""
    module = importlib.import_module(package)
    functions = [entry for name in module.__all__ for entry in _functions_of(getattr(module, name))]
    assert functions, f"{package} exports no functions or classes"
    problems = _report(functions)
    assert not problems, f"{package}: unannotated public API:\n" + "\n".join(problems)


@pytest.mark.parametrize("module", sorted({m.__name__ for m in _modules()}))
def test_public_functions_and_methods_of_every_module_are_annotated(module):
    """Beyond ``__all__``: every public module-level function and public class a module defines."""
    namespace = importlib.import_module(module)
    functions = [
        entry
        for name, value in vars(namespace).items()
        if not name.startswith("_") and getattr(_as_class(value), "__module__", None) == module
        for entry in _functions_of(value)
    ]
    problems = _report(functions)
    assert not problems, f"{module}: unannotated public API:\n" + "\n".join(problems)


@pytest.mark.parametrize("module", sorted({m.__name__ for m in _modules()}))
def test_annotated_modules_postpone_evaluation(module):
    """A module with annotated functions has ``from __future__ import annotations``: its annotations are
    never evaluated at runtime (no import cycles through names imported only under TYPE_CHECKING)."""
    namespace = importlib.import_module(module)
    defined = [
        entry
        for name, value in vars(namespace).items()
        if getattr(_as_class(value), "__module__", None) == module
        for entry in _functions_of(value)
    ]
    if any(function.__annotations__ for _, function, _ in defined):
        assert getattr(namespace, "annotations", None) is __future__.annotations
