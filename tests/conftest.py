"""The suite's set-up: one compiled-kernel cache for the session, the tiers, a fresh cache on request.

* **One cache.**  Every test, and every subprocess it starts, compiles C kernels and caches
  derived description files into one folder, set once per session as ``PARAKIN_CACHE_DIR``:
  ``$PARAKIN_TEST_CACHE_DIR`` if set (e.g. ``.cache-test``, ignored by git), else
  ``parakin-test/`` in the user's cache folder (``$XDG_CACHE_HOME``, else ``~/.cache``), apart
  from the user's own ``parakin/``.  Outside the clone because a cold cache costs over 10 CPU
  minutes of ``cc -O3`` (the Newton kernels of five mechanisms), more than the rest of the suite;
  so a second run, and a fresh clone on the same machine, reuse it.  Sharing is safe: an
  entry's name holds the sha256 of its source, compiler and CPU, a stale one is never loaded,
  and builds are locked and renamed into place (runtime/cache.py).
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
SESSION_CACHE = Path(os.environ.get("PARAKIN_TEST_CACHE_DIR")
                     or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "parakin-test").absolute()

# nodeid prefix (relative to tests/) -> why it is slow.  A prefix is a file, a test, or one
# parametrized case; it must match a collected test (a stale entry is a collection error).
# Measured on the 2-core machine with a warm cache (make test-fast, --durations=0).
DERIVES = "derives a description with SymPy (no cache can hold it)"
SYMPY = "runs SymPy's symbolic machinery (seconds)"
CC = "compiles C with the system compiler outside the kernel cache (every run, -O2/-O3, seconds)"
FROM_SCRATCH = "compiles C kernels from scratch into a fresh cache (what it checks; every run)"
CLI = "runs the command line for over 2 s"
CHILD = "starts a derivation's child process (SymPy's and CasADi's import) and lets it hit a limit"
SLOW: dict[str, str] = {
    # frame finite-element models (PyNite), two solves per pose: 1-7 s each
    "test_stiffness.py::test_stiffness_agrees_with_a_frame_finite_element_model": "frame FE models (PyNite)",
    "test_stiffness.py::test_oriented_sections_agree_with_the_frame_model": "frame FE models (PyNite)",
    "test_stiffness_bearings.py::test_bearings_agree_with_the_frame_model": "frame FE models (PyNite)",
    "test_stiffness_generated.py::test_oriented_sections_and_bearings_are_generated_as_the_model_says": "derives a "
    "3-PRS variant with SymPy (13 s CPU cold; cached in the session's cache after)",
    "test_docs.py::test_sphinx_site_builds_without_warnings": "builds the documentation site (Sphinx)",
    "test_install.py::test_wheel_installs_and_works": "builds the wheel, pip-installs it, derives from it",
    # derivations
    "test_consistency.py::test_flipped_tricept_is_refused_at_derivation": DERIVES,
    "test_consistency.py::test_wrong_transmission_is_refused": DERIVES,
    "test_consistency.py::test_a_user_file_named_like_a_builtin_is_not_the_builtin": DERIVES,
    "test_derive_boundary.py::test_sources_are_the_folders_derive_reads_and_cover_every_module_it_imports": DERIVES,
    "test_hostile_descriptions.py::test_hostile_description_derives_inert": DERIVES,
    "test_mechanisms.py::test_description_file_with_automatic_wrenches_gives_the_same_numbers": DERIVES,
    "test_rotary.py::test_watchdog_interrupts_a_long_sympy_call": SYMPY,
    "test_dynamics.py::test_body_axes_that_are_not_a_rotation_are_refused_by_derive": SYMPY,
    "test_derive_bounded.py::test_a_derivation_stuck_in_sympy_is_killed_at_its_cpu_budget": CHILD,
    "test_derive_bounded.py::test_a_child_that_hangs_without_using_cpu_is_killed_at_its_wall_limit": CHILD,
    "test_derive_bounded.py::test_the_parent_s_end_ends_the_child_and_the_announcement_comes_at_once": CHILD,
    "test_derive_bounded.py::test_the_watchdog_s_own_stop_in_the_child_is_the_same_one_line_error": CHILD,
    "test_derive_bounded.py::test_the_child_does_not_import_modules_from_the_user_s_working_folder": CHILD,
    # C compiled by the test itself (exported libraries, example programs, CasADi's C)
    "test_export_c.py::test_exported_limit_check_and_condition_number_match_the_python_api": CC,
    "test_forward_c.py::test_exported_library_compiles_strictly_and_matches_the_python_api": CC,
    "test_controllers_page.py::test_the_c_control_cycle_compiles_and_matches_the_python_api": CC,
    "test_generated.py::test_casadi_generated_c_compiles_and_agrees": CC,
    # real compilations into a fresh cache (fresh_cache)
    "test_artifacts.py::test_a_truncated_library_is_rebuilt_not_a_sigbus": FROM_SCRATCH,
    "test_control.py::test_cli_control_labels_revolute_forces_in_newton_metres_and_refuses_a_description_without_bodies": DERIVES,
    "test_control.py::test_the_control_page_s_command_runs": CLI,
    "test_cli_robustness.py::test_description_file_without_sympy_cli": FROM_SCRATCH + " (backend auto: the "
    "built-in's kernels, 25 s)",
    "test_artifacts.py::test_a_library_built_from_other_source_is_replaced": FROM_SCRATCH,
    "test_artifacts.py::test_a_library_that_never_matches_its_record_is_an_error": FROM_SCRATCH,
    "test_artifacts.py::test_a_library_without_its_record_is_rebuilt": FROM_SCRATCH,
    "test_artifacts.py::test_sigkill_during_compilation_leaves_nothing_that_breaks_later_runs": FROM_SCRATCH,
    "test_artifacts.py::test_a_read_only_cache_with_a_good_library_is_used": FROM_SCRATCH,
    "test_artifacts.py::test_cache_disk_full_while_writing_the_record": FROM_SCRATCH,
    "test_bad_input.py::test_c_kernels_compile_once_into_the_cache": FROM_SCRATCH,
    "test_bound.py::test_first_c_call_compiles_only_its_evaluator_and_the_limits_and_says_so": FROM_SCRATCH,
    "test_hardening_c.py::test_a_damaged_library_matching_its_record_is_rebuilt": FROM_SCRATCH,
    "test_hardening_c.py::test_elf_problem_names_what_is_outside_the_file": FROM_SCRATCH + " (its module fixture)",
    "test_hardening_c.py::test_a_hostile_title_exports_a_library_that_builds_with_its_own_makefile":
        "builds an exported C library with its Makefile (-O2, 5-25 s)",
    "test_export_c.py::test_exported_warm_started_forward_kinematics_keeps_the_start_chart":
        "builds the exported C library (-O0, 2 s)",
    "test_hardening_c.py::test_exported_limit_check_is_negative_at_a_non_finite_pose":
        "builds the exported C library as a shared object (-O0, 4 s)",
    "test_hardening_c.py::test_a_derived_description_with_a_hostile_title_exports_and_builds":
        DERIVES + " (a hostile title), then builds its exported C library",
    # command-line runs over 2 s (subprocesses, and two in-process simulate runs)
    "test_cli.py::test_progress_forced_into_a_pipe[retime]": CLI,
    "test_mechanisms.py::test_cli_takes_a_mechanism_by_name_and_a_trajectory": CLI,
    "test_workspace.py::test_simulate_warns_near_a_joint_limit": CLI,
    "test_budget.py::test_cli_sizes_are_refused_in_one_line": CLI + " (capped subprocesses; retime solves first)",
    "test_budget.py::test_max_memory_option_and_environment_set_the_budget": CLI,
    "test_budget.py::test_retime_warns_when_its_samples_still_exceed_a_limit": CLI + " (two retime runs)",
    "test_budget.py::test_retime_of_a_path_that_reverses_keeps_its_limits": CLI + " (a refined retime)",
    "test_budget.py::test_simulate_checks_the_rows_of_a_trajectory_file": CLI + " (two in-process simulate runs)",
    "test_budget.py::test_retime_grid_and_output_samples_are_bounded": "two toppra solves",
    # issue 30's file cases: a child under a memory cap, and SIGTERM at each of ~350 lines of a write
    "test_hardening_files.py::test_devices_and_fifos_are_refused_at_once": CLI,
    "test_hardening_files.py::test_a_trajectory_csv_takes_memory_near_its_size": "writes a 12 MB CSV, reads it "
    "in a child",
    "test_hardening_files.py::test_sigterm_at_every_line_of_the_write": "one in-process simulate run per line "
    "of the write (~1500)",
    "test_hardening_files.py::test_export_c_refuses_a_link_in_dir_and_writes_nothing": "two exports of the C library",
    # long checks of the generated code
    "test_generated_metadata.py::test_generated_names_hold_what_they_say": "traces every named intermediate "
    "of every generated evaluator (2-4 s a mechanism)",
    "test_finite_results.py::test_toppra_failure_without_force_max_does_not_ask_to_raise_it": "imports toppra and "
    "prepares three retimings with the dynamics (4-7 s)",
    "test_identification.py::test_exciting_trajectory_stays_inside_the_limits_and_beats_a_random_one": "IPOPT "
    "from two starts on the 3-PRS's CasADi regressor (4-7 s)",
    "test_identification.py::test_consistent_estimate_satisfies_its_constraints_and_equals_least_squares_inside":
    "imports cvxpy and solves two identifications and an SDP (2-3 s)",
    "test_identification.py::test_consistent_estimate_of_noisy_data_is_physical": "imports cvxpy and solves "
    "two identifications and an SDP (2-3 s)",
    "test_identification.py::test_cli_identify_writes_an_inertia_file_that_reproduces_the_forces": "the command "
    "line on 1000 samples with the SDP (2-3 s)",
    "test_identification.py::test_exciting_trajectory_under_actuator_limits": "IPOPT from one start with the "
    "actuators' rate and acceleration constraints (3-5 s)",
    "test_identification.py::test_design_simulate_identify_on_the_command_line": "designs an exciting "
    "trajectory (IPOPT), simulates and identifies it on the command line (3-5 s)",
    "test_identification_page.py::test_the_page_s_python_runs_and_prints_what_it_says": "the page's exciting "
    "trajectory (IPOPT), identification and SDP (3-6 s)",
    "test_identification_page.py::test_the_table_s_counts_are_the_computed_ones": "five base-parameter "
    "decompositions (3-6 s)",
    "test_identification_rates.py::test_recovery_statistics_from_positions_only": "200 noise draws solved "
    "twice (the rates' reference) and one identification, 1940 samples at 1 kHz (3-5 s each)",
    "test_identification_rates.py::test_encoder_steps_through_a_fitting_cutoff_do_not_warn": "an identification "
    "of 10000 samples at 1 kHz, fitted twice (3-7 s)",
    # issue 26: jerk-limited retiming (IPOPT builds its problem once per grid size, ~1 s)
    "test_retime_jerk.py::test_vertical_move_is_the_closed_form_and_ruckig": "TOPP-RA and IPOPT on 601 points "
    "(3-4 s)",
    "test_retime_jerk.py::test_cli_jerk_writes_the_jerk_columns_and_the_toppra_time": CLI + " (with the figures)",
    "test_retime_jerk.py::test_vertical_move_with_end_velocities_is_the_closed_form_and_ruckig": "TOPP-RA and "
    "IPOPT on 481 points (3 s)",
    "test_retime_jerk.py::test_time_tends_to_toppra_as_the_jerk_limit_grows": "three jerk-limited retimings (2-5 s)",
    "test_retime_jerk.py::test_force_rate_limit_holds_in_the_replayed_dynamics": "a jerk-limited retiming with the "
    "dynamics, and the dynamics on 3000 samples twice (2-3 s)",
    "test_retime_jerk.py::test_motor_torque_rate_limit_holds_on_both_branches": "a jerk-limited retiming with the "
    "dynamics, and the dynamics on 3000 samples twice (2-3 s)",
    "test_readme.py::test_docs_python_examples_run[jerk.md]": "a jerk-limited retiming at 1000 grid points "
    "(IPOPT's problem built for that size, ~1 s, and solved)",
    # dimensional synthesis: IPOPT multi-starts and a derivative-free search
    "test_design.py::test_the_design_page_example_runs_and_its_file_is_the_same_design": "two syntheses, the "
    "page's and the command line's (4-8 s)",
    "test_design.py::test_differential_evolution_reaches_the_same_objective": "SciPy differential_evolution, "
    "about 3000 evaluations (3-9 s)",
    "test_design.py::test_analytic_case_b_equals_a_at_theta_zero": "three IPOPT starts (2-6 s loaded)",
    "test_design.py::test_grid_brackets_the_optimum_and_kkt_holds": "four IPOPT starts and a 21 x 21 grid (2-6 s)",
    "test_design.py::test_pareto_front_is_monotone_and_no_grid_point_dominates_it": "four points of a Pareto "
    "front, two starts each (4-10 s)",
    "test_design.py::test_jit_compiled_problem_gives_the_same_optimum": "compiles an NLP to C (3-10 s)",
    "test_design.py::test_starts_on_a_dask_local_cluster_are_the_local_run": "a dask LocalCluster (2-5 s)",
    "test_design_objectives.py::test_pareto_front_of_stiffness_against_condition_number": "four points of a "
    "Pareto front with the stiffness objective, two starts each (2-5 s)",
}
# fixture -> why every test that uses it is slow (module-scoped fixtures that derive or run the CLI)
SLOW_FIXTURES: dict[str, str] = {
    "flipped_rps3": DERIVES + " into a cache of its own",
    "upu3": DERIVES + " (parakin.derive.generate)",
    "preset_run": CLI + " (parakin simulate --preset sprint-z3 in a subprocess, with the figures)",
}
SLOW_TIMEOUT = 900  # s: pytest-timeout for the slow tests (a loaded machine, a cold pip cache)

# --- xdist (make test, make test-fast: pytest -n auto --dist loadgroup) ---------------------------
# A module-scoped fixture is set up once per worker process that runs a test using it; these cost
# seconds (a derivation, a simulate run, a retiming, an oracle), so every test of the module that
# uses one goes to one worker (xdist_group: the file), the other tests anywhere.
XDIST_GROUPED_FIXTURES = frozenset({"preset_run", "z3_run", "flipped_rps3", "upu3", "rrs3", "z3", "ad", "bench",
                                    "oracle", "lagrange", "ad_reference"})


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
        if XDIST_GROUPED_FIXTURES.intersection(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.xdist_group(nodeid.split("::", 1)[0]))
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
