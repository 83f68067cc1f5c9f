"""The forces figure: a subplot per actuator, both designs on it, and the one-period zoom."""

import numpy as np
from bokeh.models import Range1d

from workbench.app.forces_view import ZOOMS, forces_view


def _figures(view):
    return [p.object for p in view.objects[1:]]


def test_one_subplot_per_actuator_with_every_design_and_a_shared_zoom():
    t = np.linspace(0.0, 0.5, 5001)
    f_orig = np.column_stack([1e3 * np.sin(2 * np.pi * 35 * t + k) for k in range(3)])
    f_mod = 2.0 * f_orig
    view = forces_view(
        [("original", t, f_orig), ("modified", t, f_mod)], 1 / 35, "test", ["a1", "a2", "a3"]
    )
    figs = _figures(view)
    assert [p.title.text for p in figs] == [f"f{i} (a{i}), test (Fig. 5)" for i in (1, 2, 3)]
    for i, p in enumerate(figs):
        lines = {r.name: r for r in p.renderers}
        assert set(lines) == {f"f{i + 1} original", f"f{i + 1} modified"}
        # kN on the axis; decimation keeps each curve's peak
        peak = np.max(np.abs(lines[f"f{i + 1} modified"].data_source.data["y"]))
        assert abs(peak - np.max(np.abs(f_mod[:, i])) / 1e3) <= 1e-12
        assert lines[f"f{i + 1} modified"].glyph.line_dash == [6]  # dashed, as elsewhere
    xr = figs[0].x_range
    assert isinstance(xr, Range1d) and all(p.x_range is xr for p in figs)
    assert (xr.start, xr.end) == (0.0, 0.5)
    zoom = view.objects[0]
    zoom.value = ZOOMS[1]
    assert abs(xr.start - (0.5 - 1 / 35)) <= 1e-12 and xr.end == 0.5
    zoom.value = ZOOMS[0]
    assert (xr.start, xr.end) == (0.0, 0.5)


def test_a_run_without_stored_forces_says_so():
    view = forces_view([("design", np.zeros(0), np.zeros((0, 3)))], 0.03, "x")
    assert "No stored forces" in view.object
