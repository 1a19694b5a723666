"""Every public module, class and function of ``rdc`` is documented (numpydoc).

As python-control's docstring test: a public name (not starting with ``_``, defined in
the module that is checked) has a docstring; a public function (or public method of a
public class) that takes parameters has a ``Parameters`` section naming each of them
(``a, b : float`` names both; ``*args``/``**kwargs`` by their names); a parameter whose
name ends with a unit (``_hz``, ``_us``, ``_deg``, ``_rpm``) gives the unit in brackets.
A command module's ``run(args)`` may document ``args`` as the parsed namespace.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re

import pytest

import rdc

_UNIT_SUFFIXES = ("_hz", "_us", "_deg", "_rpm")


def _modules():
    names = ["rdc"]
    for info in pkgutil.walk_packages(rdc.__path__, "rdc."):
        if info.name.endswith("__main__"):
            continue
        names.append(info.name)
    return sorted(names)


MODULES = _modules()


def _unwrap(obj):
    """A numba dispatcher's Python function (its docstring and signature)."""
    return getattr(obj, "py_func", obj)


def _public(mod):
    """``(qualified name, object)`` of every public class, function and method defined in
    ``mod``."""
    out = []
    for name, obj in vars(mod).items():
        obj = _unwrap(obj)
        if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
            continue
        if inspect.isclass(obj):
            out.append((name, obj))
            for mname, m in vars(obj).items():
                if isinstance(m, (staticmethod, classmethod)):
                    m = m.__func__
                if mname.startswith("_") or not inspect.isfunction(m):
                    continue
                out.append((f"{name}.{mname}", m))
        elif inspect.isfunction(obj):
            out.append((name, obj))
    return out


def _parameters_section(doc):
    """The names the docstring's ``Parameters`` section documents, and their text."""
    lines = doc.splitlines()
    for i, line in enumerate(lines[:-1]):
        if line.strip() == "Parameters" and set(lines[i + 1].strip()) == {"-"}:
            break
    else:
        return None
    names, current = {}, None
    for line in lines[i + 2 :]:
        if line and not line[0].isspace():
            if re.fullmatch(r"-+", line.strip()):
                names.pop(current, None)  # the header of the next section
                break
            head = line.split(" : ")[0]
            current = head
            for n in head.split(","):
                names[n.strip()] = [line]
        elif current is not None:
            for n in current.split(","):
                names.setdefault(n.strip(), []).append(line)
    return {n: "\n".join(t) for n, t in names.items()}


def _params(fn):
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return []
    out = []
    for p in sig.parameters.values():
        if p.name in ("self", "cls") or p.name.startswith("_"):
            continue  # a private parameter (``_depth`` of a recursion) is not documented
        star = {p.VAR_POSITIONAL: "*", p.VAR_KEYWORD: "**"}.get(p.kind, "")
        out.append(star + p.name)
    return out


def _problems(modname):
    mod = importlib.import_module(modname)
    bad = []
    if not (mod.__doc__ or "").strip():
        bad.append(f"{modname}: no module docstring")
    for name, obj in _public(mod):
        doc = inspect.getdoc(obj)
        if not (doc or "").strip():
            bad.append(f"{modname}.{name}: no docstring")
            continue
        if inspect.isclass(obj) or not obj.__doc__:
            continue  # a class's parameters: its attributes; an override: its base's doc
        params = _params(obj)
        if not params:
            continue
        section = _parameters_section(doc)
        if section is None:
            bad.append(f"{modname}.{name}: no Parameters section ({', '.join(params)})")
            continue
        for p in params:
            documented = section.get(p) or section.get(p.lstrip("*"))
            if documented is None:
                bad.append(f"{modname}.{name}: parameter {p} not documented")
            elif p.endswith(_UNIT_SUFFIXES) and "[" not in documented:
                bad.append(f"{modname}.{name}: parameter {p}: no [unit]")
    return bad


@pytest.mark.parametrize("modname", MODULES)
def test_public_names_documented(modname):
    bad = _problems(modname)
    assert not bad, "\n".join(bad)
