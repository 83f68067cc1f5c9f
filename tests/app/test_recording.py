"""Rerun recordings: every series of the paper study reads back with rerun's own reader."""

import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from workbench.app.recording import (
    group_of,
    group_units,
    read_recording,
    record_session,
    run_series,
    write_recording,
)
from workbench.cli import main
from workbench.sessions import load_session

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def study_session(tmp_path_factory, paper_design):
    """A study session saved with the run series schema (the shipped one may predate it)."""
    from workbench.modelfile import dumps_model
    from workbench.runs import execute
    from workbench.sessions import Session

    root = tmp_path_factory.mktemp("rec")
    s = Session(name="paper-study", model_text=dumps_model(paper_design))
    s.add_run(execute(paper_design, "study"))
    s.save(root)
    return root / "paper-study"


def test_paper_study_recording_reads_back(tmp_path, study_session):
    shutil.copytree(study_session, tmp_path / "paper-study")
    assert main(["record", str(tmp_path / "paper-study")]) == 0
    rrd = tmp_path / "paper-study" / "recordings" / "run-0001.rrd"
    assert rrd.is_file()
    back = read_recording(rrd)
    sess = load_session(tmp_path / "paper-study")
    expected = run_series(sess.runs[0], sess.design())  # SI
    units = group_units(expected)
    assert set(back) == set(expected)
    assert {
        "original/forces/f1",
        "modified/errors/imposed/y2",
        "modified/errors/non_imposed/y3",
        "original/displacements/xt",
        "modified/rms_histories/e_yt",
    } <= set(back)
    # one SI prefix per group, for both designs: forces in kN, the imposed errors (about
    # 1 µm) in µm, the non-imposed (about 1 mm) in µm or mm as their peak asks
    assert units["forces"] == (1e-3, "kN") and units["errors/imposed"] == (1e6, "µm")
    peak = max(np.abs(v).max() for k, (_, v) in expected.items() if "/non_imposed/" in k)
    assert units["errors/non_imposed"][1] == ("mm" if peak >= 1e-3 else "µm")
    for k, (t, v) in expected.items():
        tb, vb = back[k]
        # the run's series on its stored samples (the views' resolution: every 20th of the
        # 30001 steps and each column's peak); the parts' on the conveying model's own grid
        root = k.split("/")[0]
        grid = "_conveying_t" if "/parts/" in k else "_t"
        assert len(tb) == len(t) == len(sess.runs[0].arrays[root + grid]) < 1600, k
        np.testing.assert_allclose(tb, t, atol=1e-9)
        w = units[group_of(k)][0] * v
        np.testing.assert_allclose(vb, w, rtol=0, atol=1e-6 * max(np.abs(w).max(), 1e-300))
    # the recording holds the errors Table 2 was computed from (stored, not recomputed)
    summary = sess.runs[0].summary
    for which in ("original", "modified"):
        np.testing.assert_allclose(
            np.abs(back[f"{which}/errors/imposed/y2"][1]).max(),
            1e6 * summary[which]["errors"]["y2"]["max"],
            rtol=1e-6,
        )
        np.testing.assert_allclose(
            back[f"{which}/rms_histories/e_yt"][1].max(),
            units["rms_histories"][0] * summary[which]["summary"]["max_e_yt"],
            rtol=1e-6,
        )
        np.testing.assert_allclose(
            back[f"{which}/forces/f1"][1], sess.runs[0].arrays[f"{which}_f"][:, 0] / 1e3, rtol=1e-6
        )
    # the session itself is untouched (recordings are outputs beside it)
    assert load_session(tmp_path / "paper-study").revision == sess.revision


def _visible_views(item) -> list:
    """The views shown at once: a tab container shows one child, the others all of theirs."""
    import rerun.blueprint as rrb

    if isinstance(item, rrb.TimeSeriesView):
        return [item]
    children = [_visible_views(c) for c in item.contents]
    if isinstance(item, rrb.Tabs):
        return max(children, key=len, default=[])
    return [v for c in children for v in c]


def _all_views(item) -> list:
    import rerun.blueprint as rrb

    if isinstance(item, rrb.TimeSeriesView):
        return [item]
    return [v for c in item.contents for v in _all_views(c)]


def test_the_blueprint_has_few_tall_panels_named_in_words_and_units(study_session):
    """A study's recording: one tab per group, its two designs side by side (14 panels of
    about 80 px stacked before), each panel titled in words with the unit it is drawn in."""
    from workbench.app.recording import GROUPS, _blueprint

    sess = load_session(study_session)
    series = run_series(sess.runs[0], sess.design())
    units = group_units(series)
    bp = _blueprint(series, units)
    root = bp.root_container
    groups = {group_of(k) for k in series}
    assert len(root.contents) == len(groups) <= len(GROUPS)  # one tab per group
    assert len(_visible_views(root)) == 2  # original and modified, full height
    views = _all_views(root)
    assert len(views) == 2 * len(groups)
    names = [str(v.name) for v in views]
    assert "original: actuator forces [kN]" in names
    assert "modified: imposed errors [µm]" in names
    for name in names:
        assert name.endswith("]") and "_" not in name.split(":", 1)[1].replace("non-", ""), name


def test_logging_is_fast_enough_for_a_run(tmp_path):
    """Timed by the benchmark; here only a generous bound against a per-sample loop."""
    t = np.arange(30000) * 1e-5
    series = {f"s/{i}": (t, np.sin((i + 1) * 100 * t)) for i in range(20)}
    t0 = time.perf_counter()
    write_recording(tmp_path / "b.rrd", series)
    assert time.perf_counter() - t0 < 5.0
    assert len(read_recording(tmp_path / "b.rrd")) == 20


def test_record_refuses_a_session_without_series(tmp_path, paper_design):
    from workbench.modelfile import dumps_model
    from workbench.runs import execute
    from workbench.sessions import Session

    s = Session(name="dsm-only", model_text=dumps_model(paper_design))
    s.add_run(execute(paper_design, "dsm"))
    s.save(tmp_path)
    assert main(["record", str(tmp_path / "dsm-only")]) == 2
    assert record_session(tmp_path / "dsm-only") == []
    with pytest.raises(Exception):  # noqa: B017 (rerun's own error type)
        read_recording(tmp_path / "missing.rrd")


def _listening(port):
    """Local addresses listening on ``port`` (from /proc/net/tcp, IPv4 and IPv6)."""
    found = []
    for f in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(f).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.rsplit(":", 1)
            if int(p, 16) == port and state == "0A":
                found.append(addr)
    return found


def test_rerun_web_viewer_serves_on_loopback_and_stops(tmp_path):
    import urllib.request

    from workbench.app.rerun_viewer import RerunViewer

    t = np.arange(1000) * 1e-4
    rrd = write_recording(tmp_path / "v.rrd", {"f/f1": (t, np.sin(300 * t))})
    v = RerunViewer()
    try:
        url = v.start(rrd)
        assert url.startswith(f"http://127.0.0.1:{v.web_port}/")
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200
        for port in (v.web_port, v.grpc_port):
            addrs = _listening(port)
            assert addrs and all(
                a in ("0100007F", "00000000000000000000000001000000") for a in addrs
            ), addrs
    finally:
        v.stop()
    assert not v.running and _listening(v.web_port) == []
