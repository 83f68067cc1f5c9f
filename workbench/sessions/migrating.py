"""The ordered chain of migrations that brings an older session schema up to date."""

from __future__ import annotations

from .paths import SCHEMA, SessionError


# ------------------------------------------------------------------ migrations
def _migrate_1_to_2(doc: dict) -> dict:
    """Schema 1 kept the model as ``model_toml``, no revision, runs without id/status/timings."""
    out = {
        "schema": 2,
        "workbench_version": doc.get("workbench_version", "0.0"),
        "name": doc["name"],
        "revision": 0,
        "created": doc.get("created", ""),
        "modified": doc.get("created", ""),
        "model": {"text": doc["model_toml"], "source": doc.get("model_source", "")},
        "settings": {},
        "runs": [],
    }
    for i, r in enumerate(doc.get("runs", []), start=1):
        res = r.get("result", {}) if isinstance(r, dict) else None
        if not isinstance(res, dict):
            raise TypeError(f"run {i}: not a table with a 'result' table")
        out["runs"].append(
            {
                "id": f"run-{i:04d}",
                "kind": r["kind"],
                "settings": r.get("settings", {}),
                "status": "ok" if res.get("success", True) else "failed",
                "message": res.get("message", ""),
                "timings": res.get("timings", {}),
                "summary": res,
                "arrays": r.get("arrays"),
                "created": doc.get("created", ""),
            }
        )
    return out


def _migrate_2_to_3(doc: dict) -> dict:
    """Schema 2 kept one model for the session: its runs were computed with it (the only
    design a schema-2 session names), so each run takes a copy as its own."""
    out = dict(doc, schema=3, runs=[])
    for r in doc["runs"]:
        out["runs"].append(
            dict(r, model={"text": doc["model"]["text"]}) if isinstance(r, dict) else r
        )
    return out


MIGRATIONS = {1: _migrate_1_to_2, 2: _migrate_2_to_3}


def migrate(doc: dict, where: str) -> dict:
    """Bring a manifest up to ``SCHEMA`` through the ordered chain of migrations."""
    v = doc.get("schema", doc.get("version"))
    if isinstance(v, bool) or not isinstance(v, int):
        raise SessionError(f"{where}: manifest has no integer schema version")
    if v > SCHEMA:
        raise SessionError(
            f"{where}: schema {v} was written by a newer workbench; this one reads schemas up to "
            f"{SCHEMA}"
        )
    while v < SCHEMA:
        if v not in MIGRATIONS:
            raise SessionError(f"{where}: no migration from schema {v}")
        try:
            doc = MIGRATIONS[v](doc)
        except (KeyError, TypeError, AttributeError, ValueError) as exc:
            raise SessionError(f"{where}: schema {v} manifest is incomplete ({exc})") from None
        v = doc["schema"]
    return doc
