"""Write the shipped session sessions/paper-study: the paper's study, computed afresh.

    .venv/bin/python scripts/regenerate_paper_session.py

Run it when the method changes what the study gives; ``workbench replay sessions/paper-study
--recompute`` (a test) then checks it against a fresh computation.
"""

import shutil
import tempfile
from pathlib import Path

from workbench import blas
from workbench.modelfile import load_model
from workbench.runs import execute
from workbench.sessions import Session

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    blas.apply()  # an entry point: the workbench's single-threaded BLAS
    model = ROOT / "models" / "paper-feeder.toml"
    s = Session(
        name="paper-study", model_text=model.read_text(), model_source="models/paper-feeder.toml"
    )
    record = execute(load_model(model), "study", {})
    assert record.status == "ok", record.message
    s.add_run(record)
    with tempfile.TemporaryDirectory() as tmp:
        s.save(Path(tmp))
        dest = ROOT / "sessions" / "paper-study"
        shutil.rmtree(dest, ignore_errors=True)
        shutil.copytree(Path(tmp) / "paper-study", dest)
    print(f"wrote {dest}")


if __name__ == "__main__":
    main()
