"""The server's warm-up fills the caches the default workspace's first visits compute: each page then finds its
analyses computed, by the very calls it makes, and shows exactly what it shows without a warm-up."""

from __future__ import annotations

import gc
import logging
import threading
import weakref

import pytest
from test_app import new_app, open_page

from collector_model import plots
from collector_model.plots import transient_figures
from collector_model.studies import analysis
from collector_model.workbench import analysis_workbench as AW
from collector_model.workbench import log_workbench as LW
from collector_model.workbench import reproduction_workbench as RW
from collector_model.workbench import study_workbench as SW
from collector_model.workbench import transient_workbench as TW
from collector_model.workbench import validation_workbench as VW
from pages import _engine_figures as E
from pages import _log_steps as L
from pages import _maps_figures as M
from pages import _scenario_figures as F
from pages import _shared as S
from pages import _studies as T

#: The analyses and figures behind the first visits of Logs, Engine, Maps, Efficiencies, Validation, Scenarios and
#: Transients:
#: (module, function name) and how often each runs on empty caches (the Logs page reads, filters and summarises both
#: example logs; Scenarios compares at the named travel speeds and along its chart).
ANALYSES = {(LW, "read"): 2, (LW, "filtered"): 2, (LW, "log_summary"): 2,
            (plots, "log_channels_figure"): 1, (plots, "no_load_figure"): 1, (plots, "full_load_figure"): 1,
            (plots, "willans_family_figure"): 1,
            (AW, "compute_maps"): 1, (plots, "map_figure"): 1, (plots, "optimal_operation_figure"): 1,
            (analysis, "hst_tail_sensitivity"): 1, (plots, "hydraulic_tests_figure"): 1, (plots, "hst_figure"): 1,
            (AW, "validation_result"): 1, (plots, "validation_figure"): 1, (RW, "load_comparison"): 1,
            (RW, "reproduction_frame"): 1, (VW, "asabe_study"): 1, (VW, "cross_validation_study"): 1,
            (SW, "compute_scenario_maps"): 1, (SW, "comparison_table"): 2, (plots, "scenario_pair_figure"): 1,
            (plots, "scenario_comparison_figure"): 1, (TW, "transient_run"): 1, (transient_figures, "transient_figure"): 1}
CACHES = [L.cached_read, L.cached_filtered, L.cached_info, L.cached_summary, L.cached_duty_cycle,
          T.cached_hst_tail_sensitivity, S.cached_validation, S.cached_load_comparison, T.cached_reproduction,
          T.cached_asabe, T.cached_cross_validation, S.cached_maps, T.cached_scenario_maps, T.cached_comparison,
          T.cached_transient_run, S._WARMED_FIGURES]
#: The warm-up's steps after plotly's set-up, as app.py gives them.
STEPS = (E.warm_up_first_visit, M.warm_up_first_visit, L.warm_up_first_visit, T.warm_up_first_visits,
         F.warm_up_first_visit, T.warm_up_transients_first_visit)


@pytest.fixture
def computed(monkeypatch):
    """How often each analysis ran (a spy: the real function runs), on emptied caches, with the process's own
    warm-up over (it starts with the first app run of the process and would fill them too)."""
    S.start_warm_up(*STEPS)
    S._WARM_UP_STARTED[0].join(timeout=120)
    for cache in CACHES:
        cache.clear()
    counts = {}
    for module, name in ANALYSES:
        real = getattr(module, name)

        def spy(*args, _real=real, _name=name, **kwargs):
            counts[_name] = counts.get(_name, 0) + 1
            return _real(*args, **kwargs)

        monkeypatch.setattr(module, name, spy)
    return counts


def shown(at):
    """Everything the page shows as data: its tables, metrics, texts and charts."""
    return ([d.value for d in at.dataframe], [(m.label, m.value) for m in at.metric], [t.value for t in at.text],
            [c.proto.spec for c in at.get("plotly_chart")])


def first_visits():
    at = new_app()
    return [shown(open_page(at, page))
            for page in ("logs", "engine", "maps", "efficiencies", "validation", "scenarios", "transients")]


def test_after_the_warm_up_the_first_visits_compute_nothing_and_show_the_same(computed):
    cold = first_visits()
    each = {name: n for (_, name), n in ANALYSES.items()}
    assert computed == each  # the pages compute each on empty caches
    for cache in CACHES:
        cache.clear()
    computed.clear()
    for step in STEPS:
        step()
    assert computed == each
    warm = first_visits()
    assert computed == each  # every call of the pages was a cache hit, every figure built by the warm-up
    for (tables_c, *rest_c), (tables_w, *rest_w) in zip(cold, warm, strict=True):
        assert len(tables_c) == len(tables_w) > 0
        for c, w in zip(tables_c, tables_w, strict=True):
            assert c.equals(w)
        assert rest_c == rest_w


def test_a_failing_warm_up_step_is_logged_at_debug_level_and_ends_the_warm_up(computed, monkeypatch, caplog):
    def broken():
        raise RuntimeError("no plotly")

    monkeypatch.setattr(plots, "warm_up", broken)
    with caplog.at_level(logging.DEBUG, logger=S.__name__):
        S.warm_up(*STEPS)  # returns: nothing raised
    [record] = caplog.records
    assert record.levelno == logging.DEBUG and "broken" in record.getMessage() and "no plotly" in record.exc_text
    assert computed == {}  # the steps after it do not run


def test_the_warm_up_waits_while_a_page_runs():
    ran = threading.Event()
    with S.routed():  # a page run in progress, as app.py marks it
        warm_up = threading.Thread(target=S.warm_up, args=(ran.set,))
        warm_up.start()
        assert not ran.wait(timeout=0.3)
    warm_up.join(timeout=60)
    assert ran.is_set()


class _Node:
    pass


def test_what_the_warm_up_leaves_alive_is_frozen_and_its_garbage_collected_first():
    """Streamlit's collection after each page run then walks only what was made since (not the warm-up's figures)."""
    kept, dropped = [], []

    def step():
        cycle = _Node()
        cycle.itself = cycle  # garbage only a collection frees
        dropped.append(weakref.ref(cycle))
        kept.append(_Node())

    try:
        S.warm_up(step)
        assert dropped[0]() is None  # collected before the freeze, not kept for ever
        assert not any(o is kept[0] for o in gc.get_objects())  # frozen: no collection walks it
        assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()
    assert any(o is kept[0] for o in gc.get_objects())
