"""`workbench export-forces` and the one run series schema shared by `solve --series` and
sessions."""

from pathlib import Path

import numpy as np

from workbench.cli import main
from workbench.runs import SERIES_KEYS
from workbench.sessions import load_session

ROOT = Path(__file__).resolve().parents[1]
MODEL = str(ROOT / "models" / "paper-feeder.toml")


def test_series_schema_and_force_export(tmp_path, capsys):
    series = tmp_path / "run.npz"
    assert (
        main(
            [
                "solve",
                MODEL,
                "--series",
                str(series),
                "--session",
                "s",
                "--sessions-root",
                str(tmp_path / "sess"),
            ]
        )
        == 0
    )
    run = load_session(tmp_path / "sess" / "s").runs[-1]
    with np.load(series, allow_pickle=False) as z:
        for k in SERIES_KEYS:  # one schema: the same keys and values (the session stores float32)
            assert k in z.files and k in run.arrays, k
            if k == "error_labels":
                assert list(z[k]) == list(run.arrays[k])
            else:
                np.testing.assert_allclose(
                    run.arrays[k], z[k], rtol=1e-6, atol=1e-7 * np.abs(z[k]).max()
                )
        # the stored histories are Table 2's: their maxima are the run's summary
        assert np.isclose(z["e_yt"].max(), run.summary["summary"]["max_e_yt"], rtol=1e-12)
        t, f = z["t"], z["f"]
    out = tmp_path / "period.csv"
    assert (
        main(["export-forces", str(tmp_path / "sess" / "s"), "--out", str(out), "--rate", "7000"])
        == 0
    )
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert out.read_text().splitlines()[0] == "t [s],f1 [N],f2 [N],f3 [N]"
    assert data.shape == (200, 4)  # 7 kHz x 1/35 s
    np.testing.assert_allclose(np.diff(data[:, 0]), 1 / 7000, rtol=1e-6)
    # each sample is the run's force at that instant of its last period (linear between steps)
    tk = t[-1] - 1 / 35 + data[:, 0]
    for i in range(3):
        np.testing.assert_allclose(
            data[:, i + 1], np.interp(tk, t, f[:, i]), rtol=0, atol=1e-6 * np.abs(f).max()
        )  # float32 in the session
    whole = tmp_path / "run.csv"
    assert (
        main(
            [
                "export-forces",
                str(tmp_path / "sess" / "s"),
                "--out",
                str(whole),
                "--rate",
                "1000",
                "--span",
                "run",
            ]
        )
        == 0
    )
    data = np.loadtxt(whole, delimiter=",", skiprows=1)
    assert data.shape == (301, 4)
    np.testing.assert_allclose(
        data[:, 1:], f[::100], rtol=0, atol=1e-6 * np.abs(f).max()
    )  # 1 ms = 100 steps: the grid's own samples
    capsys.readouterr()
    assert (
        main(["export-forces", str(tmp_path / "sess" / "s"), "--out", str(whole), "--rate", "-3"])
        == 2
    )
    assert "rate" in capsys.readouterr().err


def test_the_rerun_page_is_served_offline_without_a_rerun_process(tmp_path):
    import urllib.request

    import psutil

    from workbench.app.recording import write_recording
    from workbench.app.rerun_page import RecordingPage, strip_external_links

    html = strip_external_links(
        '<html><head><link rel="preconnect" href="https://fonts.googleapis.com" />\n'
        '<link\n href="https://fonts.googleapis.com/css2?family=Inter" rel="stylesheet" />'
        '<link rel="icon" href="favicon.ico" /></head><body>ok</body></html>'
    )
    assert "googleapis" not in html and 'href="favicon.ico"' in html and "<body>ok</body>" in html
    assert html.index("<script>") < html.index("favicon")  # the guard comes first
    rrd = write_recording(tmp_path / "r.rrd", {"a/f1": (np.arange(10) * 1e-3, np.arange(10.0))})
    page = RecordingPage()
    try:
        url = page.show(rrd)
        assert url.startswith(f"http://127.0.0.1:{page.port}/?url=")
        base = f"http://127.0.0.1:{page.port}"
        index = urllib.request.urlopen(base + "/", timeout=10).read().decode()
        assert "fonts.googleapis" not in index and "re_viewer.js" in index
        assert (
            urllib.request.urlopen(base + page.rrd_url_path, timeout=10).read() == rrd.read_bytes()
        )
        assert page.rrd_url_path.endswith(".rrd") and page.rrd_url_path.replace("/", "%2F") in url
        assert len(urllib.request.urlopen(base + "/re_viewer_bg.wasm", timeout=30).read()) > 1e6
        # no rerun process keeps running beside it (rerun --serve-web spins a core while idle)
        assert not [
            c for c in psutil.Process().children(recursive=True) if "rerun" in " ".join(c.cmdline())
        ]
    finally:
        page.stop()
