"""Command line: ``workbench model | solve ...`` (SPEC §7).

Every command exits 0 on success and 2 with a one-line reason on bad input.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from .modelfile import ModelFileError, load_model
from .solver.design import DesignError

EXIT_BAD_INPUT = 2


class CliError(Exception):
    """Bad input detected by a command: printed as one line, exit code 2."""


def write_json_atomic(path: str | os.PathLike, data) -> None:
    """Write ``data`` as UTF-8 JSON via a temporary sibling and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2, ensure_ascii=False, allow_nan=False)
            fh.write("\n")
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


# ---------------------------------------------------------------------- model
def model_report(design) -> dict:
    """The ``workbench model`` document (SPEC §7)."""
    from .solver import Reference, assemble, natural_frequencies

    system = assemble(design)
    ref = Reference(design.reference)
    orders = ref.dominant_orders()
    labels = list(dict.fromkeys(list(design.outputs) + list(design.interest)))
    harm = ref.harmonics(labels, orders)
    return {
        "name": design.name,
        "dofs": list(system.labels),
        "forces": list(system.forces),
        "outputs": list(design.outputs),
        "natural_frequencies_hz": [float(f) for f in natural_frequencies(system)],
        "harmonics": [
            {
                "order": int(k),
                "hz": float(hz),
                "amplitude": {lab: float(harm.amplitude[j, i]) for j, lab in enumerate(labels)},
                "phase_deg": {lab: float(np.degrees(harm.phase[j, i])) for j, lab in enumerate(labels)},
            }
            for i, (k, hz) in enumerate(zip(harm.orders, harm.hz))
        ],
    }


def cmd_model(args) -> int:
    design = load_model(args.model)
    rep = model_report(design)
    print(f"model {rep['name']}: {len(rep['dofs'])} coordinates, {len(rep['forces'])} actuators")
    print("coordinates: " + " ".join(rep["dofs"]))
    print("outputs:     " + " ".join(rep["outputs"]))
    print("natural frequencies [Hz]: " + ", ".join(f"{f:.4g}" for f in rep["natural_frequencies_hz"]))
    print("dominant harmonics of the reference (amplitude [mm] of each output):")
    for h in rep["harmonics"]:
        amps = "  ".join(f"{lab} {h['amplitude'][lab] * 1e3:.4f}" for lab in rep["outputs"])
        print(f"  {h['hz']:8.2f} Hz (k={h['order']}):  {amps}")
    if args.json:
        write_json_atomic(args.json, rep)
    return 0


# ----------------------------------------------------------------------- main
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="workbench", description="Feeder workbench: inverse dynamics and DSM of linear vibratory feeders")
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("model", help="print the coordinates, natural frequencies and dominant harmonics of a model")
    m.add_argument("model", help="model file (TOML)")
    m.add_argument("--json", metavar="FILE", help="write the report as JSON (SPEC §7)")
    m.set_defaults(func=cmd_model)
    return p




def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return EXIT_BAD_INPUT if exc.code else 0
    try:
        return args.func(args)
    except (ModelFileError, DesignError, CliError) as exc:
        print(f"workbench {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        print(f"workbench {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
