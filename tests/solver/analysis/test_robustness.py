"""Monte Carlo robustness of the open-loop drive and design sweeps, run serially
(``workbench.solver.analysis.robustness`` through ``workbench.distributed`` without a client)."""

import numpy as np
import pytest
from scipy.stats import spearmanr

from workbench.distributed import nominal_drives, robustness, split
from workbench.solver.analysis.perturbation import (
    expand_tolerances,
    physical_parameters,
    sample_deviations,
    with_parameters,
)
from workbench.solver.analysis.robustness import RobustnessProblem, robustness_batch
from workbench.solver.analysis.statistics import quantiles
from workbench.solver.inverse.simulation import simulate
from workbench.solver.model.assembly import assemble
from workbench.solver.pipeline.metrics import tracking_metrics

pytestmark = pytest.mark.slow  # see pyproject: `pytest -m "not slow"`


@pytest.fixture(scope="module")
def drives(paper_design, paper_study):
    return nominal_drives(paper_design, study=paper_study)


def test_a_robustness_runs_nominal_study_reads_the_cache_and_gives_the_same_drives(
    paper_design, paper_study
):
    """A design already studied is not redefined again for its robustness run (CLI, dashboard
    worker): both halves come from the store, with the forces of the study without one; and a
    cache that has seen other designs changes nothing (the redefinition is a function of the
    design)."""
    from dataclasses import replace

    from workbench.runs import ROBUSTNESS_TIMINGS, compute_robustness
    from workbench.solver.inverse.redefinition import RedefinitionCache
    from workbench.solver.pipeline.solving import solve
    from workbench.store import default_store

    # a new store object on the run's folder, where the paper_study fixture left both halves
    cache = default_store()
    assert cache.hits == 0
    got = nominal_drives(paper_design, cache=cache)
    assert cache.hits == 2 and cache.disk_hits == 2
    for name, drive in got.items():
        np.testing.assert_array_equal(drive.f, getattr(paper_study, name).inversion.f)
    seen = RedefinitionCache()
    other = replace(paper_design, reference=replace(paper_design.reference, frequency_hz=30.0))
    solve(other, cache=seen)
    settings = {"tolerances": {"kx": 0.02}, "samples": 2}
    doc, records = compute_robustness(paper_design, settings, cache=seen)
    cold, cold_records = compute_robustness(paper_design, settings, cache=RedefinitionCache())
    assert doc["failed"] == []
    for k in ROBUSTNESS_TIMINGS + ("seconds",):
        doc.pop(k, None), cold.pop(k, None)
    for r in records + cold_records:
        r.pop("seconds")
    assert doc == cold and records == cold_records


def test_zero_tolerance_reproduces_the_nominal_solve(drives, paper_study):
    doc, _ = robustness(drives, {"stiffness": 0.0, "mass": 0.0, "damping": 0.0}, samples=2, seed=5)
    for which, res in (("original", paper_study.original), ("modified", paper_study.modified)):
        m = res.metrics
        # the samples run block-lifted and the solve's verification in modes: both the loop's
        # states to round-off of the motion (the desired amplitude), which is what an error
        # figure far smaller than the motion (e_eta) can differ by
        amplitude = np.abs(res.reference.gains(res.design.outputs)).max()
        expected = {
            **m.summary,
            **{
                f"{k}_{lab}": m.errors[lab][k]
                for lab in ("y1", "y2", "y3", "y4", "y5", "xt")
                for k in ("rms", "max")
            },
        }
        got = doc[which]["metrics"]
        assert set(got) == set(expected)
        for key, v in expected.items():
            # every sample the same plant (to the bit): the nominal run's figures to round-off
            q = got[key]
            assert q["min"] == q["max"], key
            assert q["p50"] == pytest.approx(v, rel=1e-10, abs=1e-12 * amplitude), key
    assert doc["failed"] == []


def test_seeded_quantiles_are_reproducible_whatever_the_batches(drives):
    tol = {"stiffness": 0.05}
    a, ra = robustness(drives, tol, samples=6, seed=11, batch_size=4)
    b, rb = robustness(drives, tol, samples=6, seed=11, batch_size=1)
    c, _ = robustness(drives, tol, samples=6, seed=12)
    for which in ("original", "modified"):
        assert (
            a[which]["metrics"] == b[which]["metrics"]
            and a[which]["sensitivity"] == b[which]["sensitivity"]
        )
        assert a[which]["metrics"]["max_e_yt"] != c[which]["metrics"]["max_e_yt"]
        # the quantiles are those of the sample figures
        v = [r["designs"][which]["figures"]["max_e_yt"] for r in ra]
        q = a[which]["metrics"]["max_e_yt"]
        assert (
            q["min"] == min(v)
            and q["max"] == max(v)
            and q["p50"] == pytest.approx(np.median(v), rel=1e-14)
        )
        assert q["min"] < q["p5"] < q["p50"] < q["p95"] < q["max"]
        # 5 % on the springs moves the tray's error by more than round-off
        assert q["max"] - q["min"] > 1e-3 * drives[which].nominal["max_e_yt"]


def test_one_sample_recomputed_alone_gives_the_same_figures(drives, paper_design):
    tol = expand_tolerances([d.design for d in drives.values()], {"stiffness": 0.05, "mass": 0.02})
    problem = RobustnessProblem(drives=drives, tolerances=tol, seed=3, samples=5)
    whole = [r for b in split(5, 5) for r in robustness_batch(problem, b)]
    alone = robustness_batch(problem, [3])[0]
    assert alone["deviations"] == whole[3]["deviations"]
    assert alone["designs"]["original"]["figures"] == whole[3]["designs"]["original"]["figures"]
    # and by hand: the plant at nominal * (1 + d), driven by the nominal forces, the metrics of
    # Table 2
    d = drives["modified"]
    dev = whole[3]["deviations"]
    nominal = physical_parameters(d.design)
    plant = with_parameters(
        d.design.with_changes(dsm=d.design.dsm.__class__()),
        {n: nominal[n][0] * (1 + x) for n, x in dev.items()},
    )
    system = assemble(plant)
    z = simulate(
        system,
        d.f,
        plant.simulation.ts,
        integrator=plant.simulation.integrator,
        hold=plant.simulation.hold,
    ).z
    m = tracking_metrics(
        d.t, z, system.labels, d.desired, plant.outputs, plant.interest, d.f, system.forces, 1 / 35
    )
    got = whole[3]["designs"]["modified"]["figures"]
    # the batch builds M and K from the nominal assembly and its derivatives (round-off apart
    # from assembling the plant anew)
    for key, want in (
        ("max_e_yt", m.summary["max_e_yt"]),
        ("rms_y2", m.errors["y2"]["rms"]),
        ("last_max_e_phi", m.summary["last_max_e_phi"]),
        ("max_xt", m.errors["xt"]["max"]),
    ):
        assert got[key] == pytest.approx(want, rel=1e-10, abs=0), key
    # and the plant's own design path gives the same figures (to round-off)
    want = {
        **dict(m.summary),
        **{
            f"{kind}_{lab}": m.errors[lab][kind]
            for kind in ("rms", "max")
            for lab in ("y2", "y4", "xt", "y1", "y3", "y5")
        },
    }
    alone = d.figures(plant)
    assert set(alone) == set(want)
    for key, v in want.items():
        assert alone[key] == pytest.approx(v, rel=1e-10, abs=0), key


def test_a_failing_sample_is_reported_with_its_parameters(drives, paper_design):
    doc, records = robustness(
        drives, {"ma1": 1.5, "kx": 0.02}, samples=12, seed=2, distribution="uniform"
    )
    devs = [
        sample_deviations(paper_design, {"ma1": 1.5, "kx": 0.02}, 2, i, "uniform")
        for i in range(12)
    ]
    bad = [i for i, d in enumerate(devs) if d["ma1"] <= -1.0]  # a non-positive actuator mass
    assert bad, "the seed must give at least one impossible plant"
    for which in ("original", "modified"):
        failed = [f for f in doc["failed"] if f["design"] == which]
        assert [f["sample"] for f in failed] == bad
        assert doc[which]["succeeded"] == 12 - len(bad)
        for f in failed:
            assert "actuators.a1.mass: must be positive" in f["reason"]
            ma1 = drives[which].design.actuators[0].mass
            assert (
                f["parameters"]["ma1"]
                == pytest.approx(ma1 * (1 + devs[f["sample"]]["ma1"]), rel=1e-14)
                and f["parameters"]["ma1"] <= 0
            )
            assert f["deviations"] == devs[f["sample"]]
    assert len(records) == 12


def test_sensitivity_is_the_rank_correlation(drives):
    doc, records = robustness(drives, {"kx": 0.02, "ka2": 0.02}, samples=8, seed=4)
    sens = doc["original"]["sensitivity"]["rms_xt"]
    x = {n: [r["deviations"][n] for r in records] for n in ("kx", "ka2")}
    v = [r["designs"]["original"]["figures"]["rms_xt"] for r in records]
    for s in sens:
        assert s["rank_correlation"] == pytest.approx(
            spearmanr(x[s["parameter"]], v).statistic, abs=1e-12
        )
        assert s["abs_rank_correlation"] == pytest.approx(
            spearmanr(np.abs(x[s["parameter"]]), v).statistic, abs=1e-12
        )

    def strength(s):
        return max(abs(s["rank_correlation"]), abs(s["abs_rank_correlation"]))

    assert strength(sens[0]) >= strength(sens[1])
    assert quantiles([3.0, 1.0, 2.0]) == {"min": 1.0, "p5": 1.1, "p50": 2.0, "p95": 2.9, "max": 3.0}


def test_the_robustness_module_does_not_import_scipy_stats():
    """scipy.stats and what it pulls in take about 0.7 s to import; every Dask worker imports
    this module to warm up."""
    import subprocess
    import sys

    code = (
        "import sys, workbench.distributed, workbench.solver.analysis.robustness; "
        "print('scipy.stats' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_resolve_at_zero_tolerance_is_the_nominal_solve(drives, paper_study):
    """``resolve`` runs the whole chain on the sampled plant: at zero tolerance, the nominal
    solve."""
    one = {"original": drives["original"]}
    doc, records = robustness(one, {"kx": 0.0}, samples=1, resolve=True)
    r = records[0]["designs"]["original"]["resolved"]
    m = paper_study.original.metrics
    assert r["max_e_yt"] == m.summary["max_e_yt"] and r["rms_y2"] == m.errors["y2"]["rms"]
    assert r["avg_rms_f"] == m.average_force_rms and r["rms_f2"] == m.forces["f2"]["rms"]
    assert doc["original"]["resolved"]["succeeded"] == 1


def test_a_failed_resolve_is_reported_with_its_parameters(drives):
    """A re-solve that fails (here the redefinition is asked for a margin beyond its pole bound,
    without the collocated fallback) is listed with the sample's parameters; the open-loop
    figures of the sample still count."""
    from dataclasses import replace

    d = drives["original"]
    impossible = d.design.with_changes(  # (short starts: none can succeed, they need not be long)
        redefinition=replace(d.design.redefinition, sigma=1e5, fallback="none")
    )
    doc, records = robustness(
        {"original": replace(d, design=impossible)}, {"kx": 0.02}, samples=1, seed=1, resolve=True
    )
    rs = doc["original"]["resolved"]
    assert doc["original"]["succeeded"] == 1 and rs["succeeded"] == 0 and rs["metrics"] == {}
    (f,) = rs["failed"]
    assert f["sample"] == 0 and "output redefinition" in f["reason"]
    kx = next(s.stiffness for s in d.design.supports if s.name == "kx")
    assert f["parameters"]["kx"] == pytest.approx(
        kx * (1 + records[0]["deviations"]["kx"]), rel=1e-14
    )
    assert records[0]["designs"]["original"]["figures"]["max_e_yt"] != d.nominal["max_e_yt"]


def test_a_batch_task_keeps_the_memory_it_frees():
    """The batch task tells glibc's allocator to keep freed memory (a sample's work arrays
    are megabytes, allocated and freed many times a batch), and still returns the batch."""
    import platform

    from workbench.distributed.clusters import _run_task, keep_freed_memory

    if platform.system() == "Linux" and platform.libc_ver()[0] == "glibc":
        assert keep_freed_memory() is True
    assert _run_task(lambda p, idx: [p * i for i in idx], 3, [1, 2]) == [3, 6]
