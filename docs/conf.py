"""Sphinx configuration of the parakin documentation site (`make docs`)."""

import parakin

project = "parakin"
author = "the parakin authors"
copyright = "2026, the parakin authors"
release = parakin.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinxarg.ext",
    "myst_parser",  # description-format.md, the format reference, is Markdown
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
myst_heading_anchors = 3  # "#expressions"-style links inside the Markdown page

autosummary_generate = True
# Mechanism gets its methods from mixins (inverse_methods, forward_methods, ...): show them;
# not those of builtin bases (tuple, exceptions).
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True,
                           "inherited-members": "object,tuple,dict,BaseException,Exception,ValueError,"
                                                "RuntimeError,ArithmeticError,KeyboardInterrupt"}
autodoc_typehints = "none"          # numpydoc's Parameters sections carry the types and shapes
numpydoc_show_class_members = False  # autodoc lists members; avoids duplicate stubs
numpydoc_class_members_toctree = False

exclude_patterns = ["_build", "*.png", "summary.txt"]
# no typographic dashes and quotes: "--length-unit" in the CLI help must not become "–length-unit"
smartquotes = False
templates_path = []

html_theme = "pydata_sphinx_theme"
html_title = f"parakin {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "header_links_before_dropdown": 5,
    # the search as an icon (Ctrl+K still opens it): the wide search field pushed itself and the
    # theme switcher onto a second header row at 1280 px
    "navbar_persistent": ["search-button"],
}
# the guide and reference pages at the top level are single pages: no empty "Section
# Navigation" column beside them (a page missing from a list here got one: the controllers
# page did); the API pages keep theirs (the module tree)
html_sidebars = {"*": []}
html_static_path = ["_static"]
html_css_files = ["parakin.css"]  # wrapping of long names and quoted output


# The docstrings are written for help() too, where |x| is an absolute value or a
# norm; reST would read |x| as a substitution.  Escape the bars outside ``literals``.
import re  # noqa: E402

_LITERAL = re.compile(r"(``.*?``)")


def _escape_bars(app, what, name, obj, options, lines):
    for k, line in enumerate(lines):
        if "|" in line and not line.lstrip().startswith(("+", "|")):
            parts = _LITERAL.split(line)
            lines[k] = "".join(p if p.startswith("``") else p.replace("|", r"\|") for p in parts)


def _skip_reexports(app, what, name, obj, skip, options):
    # Classes re-exported in another module's __all__ (parakin.results.Motion in
    # parakin.mechanism, ...) are documented once, in the module that defines them.
    if what == "module" and isinstance(obj, type):
        documented = getattr(app.env, "temp_data", {}).get("autodoc:module")
        if documented and obj.__module__ != documented:
            return True
    return None


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars)
    app.connect("autodoc-skip-member", _skip_reexports)
