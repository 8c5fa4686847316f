"""Test-session settings.

* One persistent compilation cache serves the whole session: both pytest-xdist workers, the
  in-process CLI calls and the CLI subprocesses (which inherit ``JAXSWIM_CACHE_DIR``). A
  program that one test file compiled is loaded, not compiled again, by every later file
  (one that is still in memory is not even traced again, below). The folder is
  ``.jax_cache`` at the repository root (git-ignored; a clean clone starts empty), or
  ``$JAXSWIM_TEST_CACHE`` (``off`` switches the cache off). It is never the user's own
  cache. JAX keys each entry on the program, its shapes, the compile options and the
  jax/jaxlib versions, so a stale entry can never be loaded.
* Compiled programs stay in memory from one test module to the next (a later module that
  calls the same program skips tracing and compiling it) until the worker holds more than
  ``_MAPS_LIMIT`` memory mappings; then they are dropped after the test. On the CPU, XLA's
  LLVM JIT maps a few memory regions per executable and keeps them while the executable is
  cached; a pytest-xdist worker that kept them all would reach the kernel's per-process
  mapping limit (``vm.max_map_count``, 65530 by default), and LLVM then aborts the worker
  inside a compilation ("Fatal Python error: Aborted" in ``backend_compile_and_load``).
* XLA compiles with little optimisation (``jax_disable_most_optimizations``, below), because
  the suite's time is mostly compiling; ``JAXSWIM_TEST_OPTIMIZE=full`` switches it back.
* Files that compile the same programs form a group (``GROUPS``) that one worker runs, one
  file after the other (``--dist loadgroup``); the groups go to the workers heaviest first.
"""

import gc
import os

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ["JAXSWIM_CACHE_DIR"] = os.environ.get("JAXSWIM_TEST_CACHE",
                                                 os.path.join(_ROOT, ".jax_cache"))
# The stored traced programs (jaxswim._programs) save a repeated call's tracing; a test
# session runs each program once from a clean clone, where storing only costs an export.
# tests/test_programs.py switches them on where it tests them (also for subprocesses).
os.environ["JAXSWIM_PROGRAMS"] = "off"
# XLA compiles with little optimisation in the test session (JAX's own switch,
# ``jax_disable_most_optimizations``: LLVM at -O0 without its expensive passes), also in the
# CLI subprocesses, which inherit it. The suite's time is mostly compiling: two thirds of
# the slow tier's worker time (docs/validation.md), and a program that runs for
# milliseconds gains nothing from optimisation that takes a minute. ``JAXSWIM_TEST_OPTIMIZE=full`` runs the
# suite on fully optimised programs, as users get them.
if os.environ.get("JAXSWIM_TEST_OPTIMIZE", "little") != "full":
    os.environ["JAX_DISABLE_MOST_OPTIMIZATIONS"] = "1"

import jax  # noqa: E402
import pytest  # noqa: E402

import jaxswim  # noqa: E402

jaxswim.enable_compilation_cache()


def _mappings():
    try:
        with open("/proc/self/maps") as f:
            return sum(1 for _ in f)
    except OSError:  # not Linux
        return 0


_EVENTS = os.environ.get("JAXSWIM_TEST_EVENTS")  # diagnostics: a file for per-test JAX times
_CONTROLLER = []  # set (pytest_configure) in a pytest-xdist controller, which runs no tests
if _EVENTS:
    import collections
    import json
    import time

    _event_seconds = collections.Counter()
    def _on_event(event, secs, fun_name=None, **kw):
        key = event if fun_name is None else f"{event} {fun_name}"
        _event_seconds[key] += secs

    jax.monitoring.register_event_duration_secs_listener(_on_event)

    import logging

    class _CacheLog(logging.Handler):  # the persistent cache's hits and misses, by key
        def emit(self, record):
            if str(record.msg).startswith("Not writing persistent cache entry"):
                _event_seconds[f"unwritten {record.args[0] if record.args else '?'}"] += 1
            elif record.args and len(record.args) == 2:
                kind = "hit" if "hit" in record.msg else "miss"
                _event_seconds[f"{kind} {record.args[0]} {record.args[1][-12:]}"] += 1

    _log = logging.getLogger("jax._src.compiler")
    _log.setLevel(logging.DEBUG)
    _log.addHandler(_CacheLog())

    # Hooks, not a fixture: a test's time includes the setup of the module fixtures it
    # is the first to use.
    def pytest_runtest_logstart(nodeid, location):
        _event_seconds.clear()
        _event_seconds["start"] = time.time()

    def pytest_runtest_logfinish(nodeid, location):
        if _CONTROLLER:
            return
        _event_seconds["wall"] = time.time() - _event_seconds["start"]
        with open(_EVENTS, "a") as f:
            f.write(json.dumps({"test": nodeid, "pid": os.getpid(), **_event_seconds}) + "\n")


#: mappings above which the compiled programs are dropped after a test: well under the
#: kernel's default limit, 65530 (the most one file added in the default suite was 4926)
_MAPS_LIMIT = int(os.environ.get("JAXSWIM_TEST_MAPS_LIMIT", "25000"))


#: how the session compiles (``JAXSWIM_TEST_OPTIMIZE``, above)
_SESSION_LITTLE = jax.config.read("jax_disable_most_optimizations")


def _compile_with_little_optimisation(little: bool):
    """Switch how XLA compiles. JAX's in-memory caches do not key on the switch, so the
    programs compiled the other way are dropped first (the persistent cache does key each
    entry on its compile options: the two kinds never mix there)."""
    if jax.config.read("jax_disable_most_optimizations") != little:
        jax.clear_caches()
        jax.config.update("jax_disable_most_optimizations", little)


@pytest.fixture(autouse=True)
def _release_compiled_programs(request):
    # ``@pytest.mark.full_optimisation``: XLA compiles fully optimised within the test, as
    # users' programs are compiled; the next test without the mark switches back, so marked
    # tests that follow one another share their programs in memory. For two kinds of test:
    # a result at the limit of float64 that depends on how XLA rounds (the stiff corner of
    # tests/test_results.py: at little optimisation its tight shooting solve runs out of
    # steps, fully optimised it finishes), and a test whose time is mostly running, not
    # compiling (long integrations, many repeated solves), where programs compiled at little
    # optimisation cost more in running than full optimisation costs in compiling
    # (docs/validation.md, "Fully optimised where a test mostly runs").
    _compile_with_little_optimisation(
        _SESSION_LITTLE and request.node.get_closest_marker("full_optimisation") is None)
    yield
    before = _mappings()  # about 5 ms
    if before > _MAPS_LIMIT:
        jax.clear_caches()
        gc.collect()
    log = os.environ.get("JAXSWIM_TEST_MAPS")  # diagnostics: a file to append counts to
    if log:
        with open(log, "a") as f:
            f.write(f"{os.getpid()} {request.node.nodeid} {before} {_mappings()}\n")


#: Tests moved to the slow tier for their cost: each took 14 s or more on this project's
#: 2-core machine (measured call times, ``--durations``; the default suite must answer in
#: 10 minutes). CI runs the slow tier too (``-m slow``), so no check is lost; a test marked
#: ``@pytest.mark.slow`` in its own file is slow for the same reason.
SLOW_TIER = {
    "tests/test_cache.py::test_cli_fills_the_cache_and_reuses_it_with_the_same_result",  # 41 s
    "tests/test_chain.py::test_fourier_and_dense_newton_solvers_agree[16-0.3]",  # 47 s
    "tests/test_chain.py::test_fourier_and_dense_newton_solvers_agree[4-0.3]",  # 35 s
    "tests/test_chain.py::test_fourier_and_dense_newton_solvers_agree[4-0.8]",  # 39 s
    "tests/test_chain.py::test_fourier_solver_solves_and_transposes_the_collocation_system",  # 45 s
    "tests/test_chain.py::test_gradients_in_every_link_quantity[4]",  # 31 s
    "tests/test_chain.py::test_uniform_filament_without_cargo_does_not_swim[16]",  # 29 s
    "tests/test_chain.py::test_uniform_filament_without_cargo_does_not_swim[4]",  # 32 s
    "tests/test_design.py::test_filament_batch_matches_single_designs_and_flags_invalid",  # 22 s
    "tests/test_space_sweep.py::test_helix_rows_are_the_single_designs",  # 36 s
    "tests/test_design.py::test_filament_cli_json_keys_and_gradient",  # 54 s
    "tests/test_design.py::test_optimize_filament_goes_through_the_model",  # 80 s
    "tests/test_figures.py::test_swimmer_file",  # 65 s
    "tests/test_gradient_methods.py::test_ad_method_matches_central_differences[i-forward]",  # 28 s
    "tests/test_gradient_methods.py::test_ad_method_matches_central_differences[i-implicit]",  # 19 s
    "tests/test_gradient_methods.py::test_ad_method_matches_central_differences[i-reverse]",  # 57 s
    "tests/test_gradient_methods.py::test_ad_method_matches_central_differences[ii-reverse]",  # 47 s
    "tests/test_gradients.py::test_gradient_with_respect_to_a_physical_parameter",  # 19 s
    "tests/test_gradients.py::test_jacobian_matches_central_differences[i]",  # 22 s
    "tests/test_hessian.py::test_hessian_at_the_stiff_corner[i]",  # 30 s
    "tests/test_hessian.py::test_hessian_equals_differences_of_the_exact_gradient[0.3-i]",  # 39 s
    "tests/test_hessian.py::test_second_derivative_of_the_issue_example",  # 31 s
    "tests/test_hydro.py::test_an_orbit_past_the_table_range_is_reported",  # 23 s
    "tests/test_hydro.py::test_bead_row_anisotropy_tends_to_two_as_the_row_gets_long",  # 40 s
    "tests/test_hydro.py::test_bead_row_converges_in_the_resolution_at_second_order",  # 37 s
    "tests/test_hydro.py::test_block_resistances_equal_the_full_solve",  # 41 s
    "tests/test_hydro.py::test_cli_simulate_with_interaction_and_bad_flags",  # 40 s
    "tests/test_hydro.py::test_extrapolated_resistance_converges_at_a_higher_order",  # 86 s
    "tests/test_hydro.py::test_generalised_resistance_is_symmetric_positive_definite[interacting]",  # 32 s
    "tests/test_hydro.py::test_optimiser_direction_is_the_case_s_whatever_the_drag",  # 35 s
    "tests/test_hydro.py::test_orbit_is_half_wave_antisymmetric_under_time_integration",  # 110 s
    "tests/test_hydro.py::test_rates_are_translation_rotation_and_reflection_invariant",  # 31 s
    "tests/test_hydro.py::test_steady_state_power_balance_and_the_small_amplitude_limit",  # 56 s
    "tests/test_hydro.py::test_sweep_names_its_drag_model_and_resume_refuses_another",  # 32 s
    "tests/test_hydro.py::test_table_interpolates_the_resistance_and_equals_the_direct_forces",  # 60 s
    "tests/test_hydro.py::test_tabulated_steady_state_and_gradient_equal_the_direct_ones",  # 76 s
    "tests/test_optimize.py::test_a_start_with_a_nonpositive_objective_is_not_converged",  # 58 s
    "tests/test_optimize.py::test_cli_newton_and_throw",  # 54 s
    "tests/test_optimize.py::test_cli_optimize_tolerance_json",  # 78 s
    "tests/test_optimize.py::test_full_model_optimum_tends_to_leading_order",  # 27 s
    "tests/test_optimize.py::test_multistart_finds_global_maximum_of_user_objective",  # 27 s
    "tests/test_profiles.py::test_one_link_attachment_is_the_paper_alpha_optimum",  # 31 s
    "tests/test_profiles.py::test_seed_reproducible_and_uniform_first",  # 38 s
    "tests/test_results.py::test_cli_reports_an_imprecise_speed",  # 19 s
    "tests/test_results.py::test_cli_shooting_budget",  # 79 s
    "tests/test_results.py::test_error_estimate_covers_a_change_of_resolution",  # 49 s
    "tests/test_results.py::test_round_off_speed_is_reported_imprecise[design0]",  # 17 s
    "tests/test_results.py::test_round_off_speed_is_reported_imprecise[design1]",  # 22 s
    "tests/test_stability.py::test_collocation_multipliers_equal_shooting_monodromy",  # 98 s
    "tests/test_steady_state.py::test_collocation_matches_shooting[i-design0-0.4]",  # 86 s
    "tests/test_steady_state.py::test_collocation_matches_shooting[ii-design3-0.4]",  # 21 s
    "tests/test_steady_state.py::test_collocation_matches_shooting[iii-design5-0.4]",  # 103 s
    "tests/test_steady_state.py::test_collocation_matches_shooting[iii-design6-1.5]",  # 15 s
    "tests/test_steady_state.py::test_general_magnetisation_swims_at_zero_stiffness",  # 17 s
    "tests/test_steady_state.py::test_long_integration_from_rest_reaches_the_orbit[i]",  # 18 s
    "tests/test_steady_state.py::test_solver_failure_is_reported",  # 18 s
    "tests/test_steady_state.py::test_spectral_convergence_in_nodes",  # 25 s
    "tests/test_steady_state.py::test_under_resolved_or_unconverged_is_flagged",  # 21 s
    "tests/test_sweep.py::test_four_emulated_devices_identical",  # 34 s
    "tests/test_sweep.py::test_results_bit_identical_however_the_batch_is_cut",  # 19 s
    "tests/test_sweep.py::test_two_processes_identical",  # 22 s
    "tests/test_waveforms.py::test_a_time_shift_changes_nothing",  # 27 s
    "tests/test_waveforms.py::test_cli_waveform_errors_exit_2_with_one_line",  # 16 s
    "tests/test_waveforms.py::test_full_model_waveform_optimum_is_the_applied_waveform",  # 20 s
    "tests/test_waveforms.py::test_full_period_collocation_matches_shooting[direction]",  # 123 s
    "tests/test_waveforms.py::test_full_period_equals_half_period_for_an_odd_drive",  # 26 s
    "tests/test_waveforms.py::test_gradient_through_the_full_period_engine",  # 19 s
    "tests/test_waveforms.py::test_leading_order_is_a_sum_over_harmonics[i]",  # 21 s
    "tests/test_waveforms.py::test_rms_bound_no_waveform_beats_the_best_sinusoid",  # 40 s
    "tests/test_waveforms.py::test_sinusoid_waveform_reproduces_the_sinusoid",  # 48 s
    "tests/test_steady_state.py::test_collocation_matches_shooting[i-design1-0.4]",  # 93 s
    "tests/test_steady_state.py::test_collocation_matches_shooting[i-design2-1.5]",  # 17 s
    "tests/test_gradient_methods.py::test_ad_method_matches_central_differences[i-naive]",  # 89 s
    "tests/test_optimize.py::test_newton_respects_bounds_and_fixed_values",  # 88 s
    "tests/test_waveforms.py::test_peak_bound_beats_the_square_wave_truncation[3]",  # 62 s
    "tests/test_waveforms.py::test_coils_and_direction_agree_at_leading_order_only",  # 41 s
}

#: Measured seconds per test file in the default suite (2 workers, from ``--durations=0``,
#: 2026-12-21; a program two files share is counted in the first), heaviest first: the
#: groups (below) are handed to the workers heaviest first, so that no heavy one starts last
#: and leaves the other worker idle.
FILE_SECONDS = {"test_design_problem.py": 120, "test_docs.py": 118,
                "test_gradient_methods.py": 76, "test_chain_space.py": 72, "test_chain.py": 62,
                "test_gradients.py": 55, "test_space_design.py": 54, "test_hang.py": 48,
                "test_results.py": 48, "test_design.py": 47, "test_wall.py": 58,
                "test_waveforms.py": 40, "test_stability.py": 39, "test_fit.py": 38,
                "test_helix.py": 33, "test_inputs.py": 32, "test_cli.py": 30,
                "test_steady_state.py": 30, "test_validation.py": 24, "test_sweep.py": 23,
                "test_dynamics.py": 18, "test_programs.py": 18, "test_chain3d.py": 16,
                "test_hydro.py": 14, "test_traced_validity.py": 13, "test_profiles.py": 12,
                "test_closed_form.py": 10, "test_figures.py": 8, "test_fuzz.py": 3,
                "test_space_sweep.py": 2, "test_optimize.py": 2}


#: Files that compile the same programs, run one after another on one worker
#: (``--dist loadgroup``), where the second finds them compiled in memory (no tracing, no
#: compiling); every other file is a group of its own.
GROUPS = {
    "test_chain_space.py": "space", "test_space_sweep.py": "space",  # jaxswim conical
    # the 8-link profile optimum and Table I's case (i) optimum
    "test_design_problem.py": "optimisers", "test_profiles.py": "optimisers",
    "test_optimize.py": "optimisers",
}


def _group(item):
    return GROUPS.get(item.path.name, item.path.name)


def pytest_configure(config):
    if getattr(config.option, "numprocesses", None) and not hasattr(config, "workerinput"):
        _CONTROLLER.append(True)
    # pytest-xdist hands the groups to the workers in collection order (below), not
    # reordered by their number of tests
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    seconds = {}  # by group
    for name in {item.path.name for item in items}:
        group = GROUPS.get(name, name)
        seconds[group] = seconds.get(group, 0) + FILE_SECONDS.get(name, 0)
    for item in items:
        if item.nodeid in SLOW_TIER:
            item.add_marker(pytest.mark.slow)
        item.add_marker(pytest.mark.xdist_group(_group(item)))
    # heaviest group first, its files whole and in their order (the sort is stable)
    items.sort(key=lambda item: (-seconds[_group(item)], _group(item)))
