"""Issue 24: ``Presenter.run_view`` received no settings, so a network report marked
suspects at the default alpha0 whatever ``--alpha0`` said (the Gama listing's and the
network plot's orange). The views now get the screening's settings and each run's
per-test level: a suspect is an observation with |w| above the run's critical value,
the level the screening decided that run at."""
from __future__ import annotations

import numpy as np
import pytest

from snoop import registry
from snoop.output.compare import run_views
from snoop.screening import ScreenSettings
from snoop.statistics import normal_critical, observation_statistics
from snoop.synthetic.network import direction_distance_network

pytest.importorskip("matplotlib")

LOOSE = dict(alpha0=0.05, familywise=None, max_runs=1)       # one run, tested at 5 %, no family-wise cap


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    path = direction_distance_network(4, 4, seed=7).write(tmp_path_factory.mktemp("net") / "grid.gkf")
    return registry.read_case(path)


def _suspects(rec) -> set:
    """(kind, group, point) of the run's observations with |w| above its critical value,
    from the run's own statistics."""
    st = observation_statistics(rec.result)
    obs = rec.result.observations
    crit = normal_critical(rec.alpha)
    sel = rec.result.active & (np.nan_to_num(np.abs(st.w)) > crit) & ~obs.constraint
    return {(str(obs.kind[i]), str(obs.group[i]), str(obs.point[i])) for i in np.flatnonzero(sel)}


def test_a_network_report_marks_suspects_at_the_screenings_level(case):
    presenter = registry.presenter_for("network")
    loose = registry.screen(case, ScreenSettings(keep_runs=True, **LOOSE))
    default = registry.screen(case, ScreenSettings(keep_runs=True, max_runs=1))
    rec = loose.runs[0]
    assert rec.alpha == 0.05
    expected = _suspects(rec)
    assert expected, "the noise of 100 observations exceeds 1.96 somewhere"
    assert not _suspects(default.runs[0])                     # and nowhere 3.29: the default marks none
    (view,) = run_views(loose, presenter)
    assert {(str(k), str(g), str(p)) for k, g, p, _ in view.flagged} == expected
    (view,) = run_views(default, presenter)
    assert view.flagged == []


def test_the_network_plot_draws_the_suspects_of_the_screenings_level(case):
    from snoop.output.figures import ORANGE
    presenter = registry.presenter_for("network")
    loose = registry.screen(case, ScreenSettings(keep_runs=True, **LOOSE))
    rec = loose.runs[0]
    (view,) = run_views(loose, presenter)
    fig = presenter.overview(rec.model, rec.result, "grid", view.flagged, (), loose.settings, rec.alpha)
    ax = fig.axes[0]
    orange = [ln for ln in ax.lines if ln.get_color() == ORANGE]
    assert len(orange) == len(_suspects(rec))
    caption = presenter.overview_caption("run 1", False, loose.settings, rec.alpha)
    assert "critical value 1.96" in caption


def test_the_report_passes_the_settings(case, tmp_path):
    from snoop.output.html import write_report
    loose = registry.screen(case, ScreenSettings(keep_runs=True, **LOOSE))
    page = write_report(loose, tmp_path, registry.presenter_for("network"))
    text = page.read_text(encoding="utf-8")
    assert "above the run&#x27;s critical value 1.96" in text or "above the run's critical value 1.96" in text
