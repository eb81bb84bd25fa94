"""The suite's set-up: one compiled-kernel cache for the session, the tiers, a fresh cache on request.

* **One cache.**  Every test, and every subprocess it starts, compiles C kernels and caches
  derived description files into one folder, ``.cache-test/`` in the repository (ignored by git;
  ``$PARAKIN_TEST_CACHE_DIR`` to put it elsewhere), set once per session as
  ``PARAKIN_CACHE_DIR``.  A second run reuses it: the cache's keys are the sha256 of the
  source and the compiler and CPU, so a stale entry is never loaded (``make clean`` removes it).
* **A fresh cache on request.**  A test that checks compilation or derivation from scratch, or
  damages, fills, hides or races the cache, says so by taking the ``fresh_cache`` fixture: an
  empty folder of its own as ``PARAKIN_CACHE_DIR`` (``tmp_path / "cache"``, not yet created),
  in-process kernels forgotten before and after.  (A few set ``PARAKIN_CACHE_DIR`` themselves:
  to a file, to ``tmp_path`` itself, or in a module-scoped fixture.)
* **Tiers.**  ``slow`` is set here, from the tables :data:`SLOW` (tests) and
  :data:`SLOW_FIXTURES` (every test using the fixture), found with ``--durations=0`` of full
  runs: SymPy derivations, pip installs, the Sphinx build, subprocess runs of the command line
  over 2 s with a warm cache.  ``make test-fast`` is ``pytest -m "not slow"``; ``make test`` runs
  all.  Slow tests get a longer pytest-timeout (:data:`SLOW_TIMEOUT`) than the default (pyproject).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from parakin.runtime import evaluators as ev

ROOT = Path(__file__).resolve().parents[1]
SESSION_CACHE = Path(os.environ.get("PARAKIN_TEST_CACHE_DIR") or ROOT / ".cache-test")

# nodeid prefix (relative to tests/) -> why it is slow.  A prefix is a file, a test, or one
# parametrized case; it must match a collected test (a stale entry is a collection error).
DERIVES = "derives a description with SymPy (no cache can hold it)"
SLOW: dict[str, str] = {
    "test_docs.py::test_sphinx_site_builds_without_warnings": "builds the documentation site (Sphinx)",
    "test_install.py::test_wheel_installs_and_works": "builds the wheel, pip-installs it, derives from it",
    "test_consistency.py::test_flipped_tricept_is_refused_at_derivation": DERIVES,
    "test_consistency.py::test_wrong_transmission_is_refused": DERIVES,
    "test_consistency.py::test_a_user_file_named_like_a_builtin_is_not_the_builtin": DERIVES,
    "test_derive_boundary.py::test_sources_are_the_folders_derive_reads_and_cover_every_module_it_imports": DERIVES,
    "test_hostile_descriptions.py::test_hostile_description_derives_inert": DERIVES,
    "test_mechanisms.py::test_description_file_with_automatic_wrenches_gives_the_same_numbers": DERIVES,
}
# fixture -> why every test that uses it is slow (module-scoped fixtures that derive)
SLOW_FIXTURES: dict[str, str] = {
    "flipped_rps3": DERIVES + " into a cache of its own",
    "upu3": DERIVES + " (parakin.derive.generate)",
}
SLOW_TIMEOUT = 900  # s: pytest-timeout for the slow tests (a loaded machine, a cold pip cache)


def pytest_configure(config):
    os.environ["PARAKIN_CACHE_DIR"] = str(SESSION_CACHE)


def _prefix_matches(nodeid: str, prefix: str) -> bool:
    return nodeid == prefix or nodeid.startswith(prefix + "::") or nodeid.startswith(prefix + "[")


@pytest.hookimpl(tryfirst=True)  # before -k / -m deselect: the whole collection is seen
def pytest_collection_modifyitems(config, items):
    used, files = set(), set()
    timeout = config.pluginmanager.hasplugin("timeout")  # pytest-timeout (the dev extra)
    for item in items:
        nodeid = item.nodeid.removeprefix("tests/")
        files.add(nodeid.split("::", 1)[0])
        why = next((SLOW_FIXTURES[f] for f in getattr(item, "fixturenames", ()) if f in SLOW_FIXTURES), None)
        for prefix, reason in SLOW.items():
            if _prefix_matches(nodeid, prefix):
                why = reason
                used.add(prefix)
        if why is not None:
            item.add_marker(pytest.mark.slow(reason=why))
        if timeout and item.get_closest_marker("slow") and not item.get_closest_marker("timeout"):
            item.add_marker(pytest.mark.timeout(SLOW_TIMEOUT))
    # an entry naming a collected file but no collected test is stale (a renamed test would
    # silently move to the fast tier); not checked when single tests were asked for
    if not any("::" in str(a) for a in config.args):
        stale = [p for p in SLOW if p.split("::", 1)[0] in files and p not in used]
        if stale:
            raise pytest.UsageError(f"tests/conftest.py: SLOW names no collected test: {', '.join(stale)}")


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    """An empty compiled-kernel and description cache of this test's own: ``PARAKIN_CACHE_DIR``
    is ``tmp_path / "cache"`` (not yet created; subprocesses inherit it), and the kernels already
    loaded are forgotten before and after.  For the tests that check a build or a derivation from
    scratch, or break the cache; all others share the session's."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("PARAKIN_CACHE_DIR", str(cache))
    ev.clear_caches()
    yield cache
    monkeypatch.undo()
    ev.clear_caches()


@pytest.fixture(autouse=True, scope="module")
def _session_cache_restored():
    """A module that points PARAKIN_CACHE_DIR elsewhere (a module-scoped fixture whose set-up
    failed before its clean-up) does not move the rest of the session there."""
    yield
    if os.environ.get("PARAKIN_CACHE_DIR") != str(SESSION_CACHE):
        os.environ["PARAKIN_CACHE_DIR"] = str(SESSION_CACHE)
        ev.clear_caches()
