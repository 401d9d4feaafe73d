"""Every public name is documented the numpydoc way, with units (issue: documentation).

The public names are ``rrr_analysis.__all__`` and ``rrr_analysis.optimal.__all__``; for each
class, its public methods and properties too.  numpydoc's own validator checks each
docstring (summary, Parameters matching the signature, Returns, Examples, ...); the checks
left out are the optional sections (See Also, an extended summary) and, for methods and
properties only, Examples.  Besides numpydoc's rules, a parameter that is a number or an
array names its unit in square brackets (``[s]``, ``[rad/s]``, ``[-]`` for a pure number),
and data constants carry a ``#:`` comment that the API reference shows.
"""

import inspect
import re

import pytest

numpydoc_validate = pytest.importorskip("numpydoc.validate")

from rrr_analysis._api import constant_home, is_constant, public_objects  # noqa: E402

#: numpydoc checks that are optional here: See Also, an extended summary
IGNORED = {"SA01", "ES01"}
#: ... and, for methods and properties, an Examples section
IGNORED_FOR_MEMBERS = IGNORED | {"EX01"}
#: a parameter whose type names one of these is a quantity: it needs a unit
QUANTITY = re.compile(r"\b(float|array|ndarray|array_like|complex)\b")
#: a unit in brackets: ``[-]``, ``[%]`` or text with a letter (``[rad/s]``, ``[m, m, rad]``
#: per component), so that a numeric interval such as ``[0, 1]`` is not taken for a unit
UNIT = re.compile(r"\[(?:-|%|[^\]]*[A-Za-z][^\]]*)\]")


PUBLIC = public_objects()
CALLABLES = [(n, o) for n, o in PUBLIC if not is_constant(o)]
DATA = [(n, o) for n, o in PUBLIC if is_constant(o)]


def _members():
    out = []
    for _, cls in CALLABLES:
        if not inspect.isclass(cls):
            continue
        for attr, value in vars(cls).items():
            if attr.startswith("_"):
                continue
            if isinstance(value, (staticmethod, classmethod)):
                value = value.__func__
            if inspect.isfunction(value) or isinstance(value, property):
                out.append(f"{cls.__module__}.{cls.__qualname__}.{attr}")
    return out


def _path(obj):
    return f"{obj.__module__}.{obj.__qualname__}"


def _errors(path, ignored):
    result = numpydoc_validate.validate(path)
    return [f"{code}: {msg}" for code, msg in result["errors"] if code not in ignored]


def _unitless_quantities(path):
    doc = numpydoc_validate.Validator._load_obj(path)
    parsed = numpydoc_validate.get_doc_object(doc)
    bad = []
    for param in parsed["Parameters"]:
        if QUANTITY.search(param.type) and not UNIT.search(" ".join(param.desc)):
            bad.append(f"{param.name} ({param.type}) names no unit in [brackets]")
    return bad


def _is_protocol(obj):
    return inspect.isclass(obj) and getattr(obj, "_is_protocol", False)


@pytest.mark.parametrize("name,obj", CALLABLES, ids=[n for n, _ in CALLABLES])
def test_public_name_passes_numpydoc_validation(name, obj):
    # a typing.Protocol has no constructor of its own (its signature is *args, **kwargs):
    # it documents the methods it asks for instead of parameters
    ignored = IGNORED | ({"PR01", "PR02"} if _is_protocol(obj) else set())
    assert _errors(_path(obj), ignored) == []


@pytest.mark.parametrize("path", _members())
def test_public_member_passes_numpydoc_validation(path):
    assert _errors(path, IGNORED_FOR_MEMBERS) == []


@pytest.mark.parametrize("name,obj", CALLABLES, ids=[n for n, _ in CALLABLES])
def test_every_quantity_parameter_names_its_unit(name, obj):
    assert _unitless_quantities(_path(obj)) == []


@pytest.mark.parametrize("path", _members())
def test_every_quantity_parameter_of_a_member_names_its_unit(path):
    assert _unitless_quantities(path) == []


@pytest.mark.parametrize("name,obj", DATA, ids=[n for n, _ in DATA])
def test_public_constant_is_documented(name, obj):
    from sphinx.pycode import ModuleAnalyzer

    module, _, short = constant_home(name).rpartition(".")
    docs = ModuleAnalyzer.for_module(module).find_attr_docs()
    assert any(attr == short and "".join(lines).strip() for (_, attr), lines in docs.items()), (
        f"{name} has no '#:' comment in {module}")


def test_the_checks_catch_an_undocumented_function():
    """The validator is live: a function with a bare docstring fails every rule above."""
    errors = numpydoc_validate.validate("tests.test_docstrings._bare")["errors"]
    codes = {code for code, _ in errors}
    assert {"PR01", "RT01", "EX01"} <= codes
    assert _unitless_quantities("tests.test_docstrings._no_unit") == [
        "dt (float) names no unit in [brackets]", "gain (float) names no unit in [brackets]"]
    assert _unitless_quantities("tests.test_docstrings._with_units") == []


def _bare(x):
    """Do something."""
    return x


def _no_unit(dt, gain):
    """Step once.

    Parameters
    ----------
    dt : float
        The sample period.
    gain : float
        A factor in [0, 1].
    """


def _with_units(dt, gain, ratio):
    """Step once.

    Parameters
    ----------
    dt : float
        The sample period [s].
    gain : float
        A voltage per angle [V/rad].
    ratio : float
        A ratio [-].
    """


def test_the_api_reference_lists_every_public_name():
    """docs/api.rst names every public callable (its page) and constant (its home)."""
    from pathlib import Path

    api = (Path(__file__).resolve().parents[1] / "docs" / "api.rst").read_text()
    listed = set(re.findall(r"^   (\w+)$", api, re.M))
    homes = set(re.findall(r"^\.\. autodata:: ([\w.]+)$", api, re.M))
    callables = {name.rsplit(".", 1)[1] for name, _ in CALLABLES}
    assert listed == callables
    assert homes == {constant_home(name) for name, _ in DATA}  # where their '#:' is
