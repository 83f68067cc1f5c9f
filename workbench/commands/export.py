"""``workbench export-forces``: a run's forces as a drive signal (CSV)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..atomic import atomic_path
from ..modelfile import load_model
from ..parsing import CliError, _budget
from ..runs import RUN_KINDS


def cmd_export_forces(args) -> int:
    """A run's forces as a drive signal (CSV): from a session's run, or a fresh solve of a model."""
    from ..drive import forces_csv, resample_forces, stored_forces

    src = Path(args.source)
    if src.is_file():  # a model file: the causal solve, its forces
        from ..runs import compute_solve, series_arrays

        design = load_model(src)
        _check_export_size(args, design)  # before the solve
        res = compute_solve(design, {"method": args.method})
        if not res.success:
            raise CliError(f"{src}: the solve failed: {res.message}")
        arrays, pre = series_arrays(res, dtype=np.float64), ""
    else:
        from ..sessions import load_session

        sess = load_session(src)
        design = sess.design()
        _check_export_size(args, design)
        runs = [
            r
            for r in sess.runs
            if RUN_KINDS[r.kind].designs and (args.run is None or r.id == args.run)
        ]
        if not runs:
            raise CliError(
                f"{src}: no solve or study run with forces"
                + (f" with id {args.run}" if args.run else "")
            )
        run = runs[-1]
        design = run.design()  # the period of the design the forces were computed with
        arrays = run.arrays
        names = RUN_KINDS[run.kind].design_names()  # {"design": ""} or a study's two
        pre = names.get(args.design, names.get("design", ""))
        if pre + "f" not in arrays:
            raise CliError(f"{src}: run {run.id} holds no forces for {args.design!r}")
    try:
        t, f = resample_forces(
            *stored_forces(arrays, pre, args.span),
            args.rate,
            args.span,
            1.0 / design.reference.frequency_hz,
        )
    except ValueError as exc:
        raise CliError(str(exc)) from None
    text = forces_csv(t, f, [f"f{i + 1}" for i in range(f.shape[1])])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out, suffix=".tmp.csv", what="--out") as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    print(f"wrote {len(t)} samples of {f.shape[1]} forces ({args.span}, {args.rate:g} Hz) to {out}")
    return 0


def _check_export_size(args, design) -> None:
    span = design.simulation.duration if args.span == "run" else 1.0 / design.reference.frequency_hz
    _budget().check_export_samples(args.rate, span)
