"""Sphinx configuration of the rrr_analysis documentation.

Build (from the repository's root, after ``pip install -e ".[docs]"``)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html

``-W`` turns every warning into an error: a broken cross reference, a docstring numpydoc
cannot parse or an example of the gallery that raises fails the build.
"""

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("RRR_ANALYSIS_QUIET", "1")

import rrr_analysis  # noqa: E402

project = "rrr_analysis"
author = "the rrr_analysis developers"
copyright = "2026, the rrr_analysis developers"
release = version = rrr_analysis.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "**.ipynb_checkpoints", "examples/README.txt"]
templates_path = ["_templates"]
# the gallery's scraper is a function: Sphinx cannot pickle it into its cache (it rebuilds
# the pages instead), which is no fault of the docs
suppress_warnings = ["config.cache"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3

# -- API reference -------------------------------------------------------------------------
autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"members": False}
autodoc_typehints = "none"  # the numpydoc sections carry the types
numpydoc_show_class_members = False  # the class template lists them
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False  # types are text; references are written as roles
# a broken reference is an error (-W), except to the types of other projects, whose
# inventories the build does not fetch (it runs offline)
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"python:.*"),
    (r"std:term", r"python:.*"),
    (r"py:.*", r"(numpy|np|scipy|casadi|ca|control|ct|matplotlib|mpl|pandas|pd|pyarrow|"
               r"dask|distributed|SALib|toppra|pathlib|os|collections|typing|enum|"
               r"dataclasses|datetime|concurrent|tqdm|jinja2)(\..*)?"),
    (r"py:(class|obj)", r"(int|float|str|bool|complex|bytes|tuple|list|dict|set|frozenset|"
                        r"None|object|type|callable|Callable|Iterable|Iterator|Sequence|"
                        r"Mapping|Path|Exception|ValueError|TypeError|KeyError|RuntimeError|"
                        r"OSError|FileNotFoundError|KeyboardInterrupt|array|ndarray|"
                        r"Figure|Axes|DataFrame|TimeResponseData|NonlinearIOSystem|"
                        r"StateSpace|TransferFunction|Function|MX|SX|DM|Opti|Client|"
                        r"LocalCluster|Future|numbers|generator)"),
]

# -- Gallery -------------------------------------------------------------------------------
_SHOWN = {}


def _figures_outside_pyplot(block, block_vars, gallery_conf):
    """Scrape the figures that the toolkit's ``plot`` methods return (matplotlib figures
    outside pyplot, which sphinx-gallery's own scraper does not see): every such figure
    bound to a name of the example after a block, once."""
    from matplotlib.figure import Figure
    from sphinx_gallery.scrapers import figure_rst

    shown = _SHOWN.setdefault(block_vars["src_file"], {})  # id -> figure, kept alive
    paths = []
    for value in list(block_vars["example_globals"].values()):
        if not isinstance(value, Figure) or id(value) in shown:
            continue
        shown[id(value)] = value  # a pyplot figure too: sphinx-gallery's scraper shows it
        if value.canvas.manager is None:
            path = next(block_vars["image_path_iterator"])
            value.savefig(path, dpi=100, bbox_inches="tight")
            paths.append(path)
    return figure_rst(paths, gallery_conf["src_dir"])


sphinx_gallery_conf = {
    # ours first: the matplotlib scraper closes pyplot's figures, which then look unmanaged
    "image_scrapers": (_figures_outside_pyplot, "matplotlib"),
    "examples_dirs": ["tutorial", "examples"],
    "gallery_dirs": ["auto_tutorial", "auto_examples"],
    "filename_pattern": r"/",  # run every example during the build
    "abort_on_example_error": True,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "matplotlib_animations": False,
    "reset_modules": ("matplotlib",),
    # a block that ends in ax.legend() or ax.set(...) shows no "<matplotlib... at 0x...>"
    "ignore_repr_types": r"matplotlib[.]|<class 'list'>",
}

# -- HTML ----------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"rrr_analysis {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
}
html_static_path = []


# -- One page per public name --------------------------------------------------------------
# A public object is documented once, under the name users write (``rrr_analysis.simulate``),
# while docstrings may refer to it where it is defined (``rrr_analysis.simulation.simulate``):
# such a reference resolves to the public page.
def _public_paths():
    from rrr_analysis._api import is_constant, public_objects

    paths = {}
    for public, obj in public_objects():
        if not is_constant(obj):
            paths.setdefault(f"{obj.__module__}.{obj.__qualname__}", public)
    # a name in both namespaces is documented under rrr_analysis
    for name in rrr_analysis.optimal.__all__:
        if name in rrr_analysis.__all__:
            paths[f"rrr_analysis.optimal.{name}"] = f"rrr_analysis.{name}"
    return paths


_PUBLIC = {}


def _data_paths():
    """Each public constant is documented where it is assigned (its ``#:`` comment is
    there): ``LAWS``, ``rrr_analysis.LAWS`` -> ``rrr_analysis.controllers.LAWS``."""
    from rrr_analysis._api import constant_home, is_constant, public_objects

    paths = {}
    for public, obj in public_objects():
        if is_constant(obj):
            home, name = constant_home(public), public.rpartition(".")[2]
            for alias in (name, public):
                paths.setdefault(alias, home)
    return paths


def _candidates(node):
    """Public targets a reference may mean: its own, the public path of where the object
    is defined, a constant's home, or a short name (``SimulationResult``, ``Plant.rhs``, or
    a member of the class being documented)."""
    if not _PUBLIC:
        _PUBLIC.update(_public_paths())
        _DATA.update(_data_paths())
    target = node["reftarget"].lstrip("~.")
    if target in _DATA:
        yield _DATA[target]
    for private in sorted(_PUBLIC, key=len, reverse=True):
        if target == private or target.startswith(private + "."):
            yield _PUBLIC[private] + target[len(private):]
    first = target.split(".")[0]
    for space in ("rrr_analysis", "rrr_analysis.optimal"):
        if first in _SHORT.get(space, ()):
            yield f"{space}.{target}"
    cls = node.get("py:class")
    if cls:
        module = node.get("py:module") or "rrr_analysis"
        yield f"{module}.{cls}.{target}"


_SHORT = {"rrr_analysis": set(rrr_analysis.__all__),
          "rrr_analysis.optimal": set(rrr_analysis.optimal.__all__)}
_DATA = {}


def _lookup(path):
    """The object at a dotted path, or a missing sentinel (modules imported on the way)."""
    import importlib

    parts = path.split(".")
    if not all(parts):  # "", ".x", "x..y": no such path
        return _MISSING
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except (ImportError, TypeError, ValueError):
            continue
        for part in parts[i:]:
            fields = getattr(obj, "__dataclass_fields__", {})
            if part in fields:
                obj = fields[part]
                continue
            try:
                obj = getattr(obj, part)
            except AttributeError:
                return _MISSING
        return obj
    return _MISSING


_MISSING = object()


def _exists_in_package(node):
    """Does the reference name a real module, function, constant, attribute or field of the
    package (one without a page of its own)?  Looked up where the documented object lives:
    its module and its class."""
    import importlib

    target = node["reftarget"].lstrip("~.")
    if target.startswith("rrr_analysis"):
        return _lookup(target) is not _MISSING
    homes = []
    doc = node.get("refdoc", "").rsplit("/", 1)[-1]
    documented = _lookup(doc) if doc.startswith("rrr_analysis") else _MISSING
    for obj in (documented, getattr(documented, "fget", None)):
        if obj is _MISSING or obj is None:
            continue
        if hasattr(obj, "__module__"):
            homes.append(obj.__module__)
            qualname = getattr(obj, "__qualname__", "")
            parts = qualname.split(".")
            for i in range(len(parts), 0, -1):
                homes.append(f"{obj.__module__}." + ".".join(parts[:i]))
    module = node.get("py:module")
    if module:  # a module's own text (docs/modules.rst), and its package's siblings
        homes += [module, module.rpartition(".")[0]]
    cls = node.get("py:class")
    if cls:
        homes.append(f"{module or 'rrr_analysis'}.{cls}")
    try:
        importlib.import_module(f"rrr_analysis.{target.split('.')[0]}")
        homes.append("rrr_analysis")
    except ImportError:
        pass
    return any(_lookup(f"{home}.{target}") is not _MISSING for home in homes if home)


def _resolve_to_public(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    domain = env.get_domain("py")
    for new in _candidates(node):
        found = domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"], new,
                                    node, contnode)
        if found is not None:
            return found
    if _exists_in_package(node):
        return contnode  # real, but no page of its own: shown as code, without a link
    return None


def _is_property_of(attr, class_path):
    """The class template's test: is ``attr`` a property of the class at ``class_path``?"""
    import importlib
    import inspect

    module, _, name = class_path.rpartition(".")
    cls = getattr(importlib.import_module(module), name)
    return isinstance(inspect.getattr_static(cls, attr, None), property)


def _add_template_tests(app):
    # autosummary renders its stubs with its own jinja environment; give it the test
    from sphinx.ext.autosummary import generate

    original = generate.AutosummaryRenderer.__init__

    def init(self, *args, **kwargs):
        original(self, *args, **kwargs)
        self.env.tests["is_property_of"] = _is_property_of

    generate.AutosummaryRenderer.__init__ = init


def setup(app):
    app.connect("missing-reference", _resolve_to_public)
    app.connect("builder-inited", _add_template_tests, priority=100)
