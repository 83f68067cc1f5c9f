"""The result tables as HTML, read from a run's stored summary: Tables 1 and 2 and a solve's."""

from __future__ import annotations

from html import escape

from ..format import dsm_value, eng, noise_free

__all__ = [
    "TABLE_CSS",
    "KIND_UNIT",
    "table1_html",
    "table2_html",
    "solve_html",
    "search_note",
    "actuators_html",
]

TABLE_CSS = (
    # a table wider than its pane scrolls sideways instead of losing its last columns
    ":host {overflow-x: auto; max-width: 100%;} "
    "table {border-collapse: collapse; font-variant-numeric: tabular-nums;} th, td "
    "{white-space: nowrap; padding: 2px 7px;} "
    "td:not(:first-child) {text-align: right;} tr:nth-child(even) td {background: #f4f6f8;} th "
    "{text-align: center;}"
)
KIND_UNIT = {
    "actuator_mass": "kg",
    "nodal_mass": "kg",
    "actuator_stiffness": "N/m",
    "support_stiffness": "N/m",
    "EI": "N m^2",
    "rhoA": "kg/m",
}


def table2_html(rows):
    def pct(x):
        return "-" if x is None else f"{x:+.1f} %"

    body = "".join(
        f"<tr><td>{r['label']}</td><td>{eng(r['original'], r.get('unit', ''))}</td><td>"
        f"{eng(r['modified'], r.get('unit', ''))}</td>"
        f"<td>{pct(r['variation_pct'])}</td><td>"
        f"{eng(r['paper_original'], r.get('unit', ''))}</td>"
        f"<td>{eng(r['paper_modified'], r.get('unit', ''))}</td></tr>"
        for r in rows
    )
    return (
        "<table class='t2'><tr><th>Table "
        "2</th><th>original</th><th>modified</th><th>variation</th><th>paper original</th>"
        f"<th>paper modified</th></tr>{body}</table>"
    )


def solve_html(doc):
    """One run's figures: errors per coordinate, the Fig. 10 maxima, forces, the NMP floor."""
    outs = set(doc["outputs"])

    def unit(lab):
        return "deg" if "phi" in lab else "m"

    # each kind's round-off as 0 (a symmetric tray's phi3 at 1e-12 deg)
    shown = {lab: dict(v) for lab, v in doc["errors"].items()}
    for u in ("m", "deg"):
        labs = [lab for lab in shown if unit(lab) == u]
        for k in ("rms", "max"):
            for lab, x in zip(labs, noise_free([shown[lab][k] for lab in labs]), strict=True):
                shown[lab][k] = x
    body = "".join(
        f"<tr><td>e_{lab}{' (imposed)' if lab in outs else ''}</td><td>"
        f"{eng(v['rms'], unit(lab))}</td>"
        f"<td>{eng(v['max'], unit(lab))}</td></tr>"
        for lab, v in shown.items()
    )
    body += "".join(
        f"<tr><td>{k.replace('_', ' ', 1).replace('_e_', ' e_')}</td><td></td><td>"
        f"{eng(v, unit(k))}</td></tr>"
        for k, v in doc["summary"].items()
    )
    body += "".join(
        f"<tr><td>{f}</td><td>{eng(v['rms'], 'N')}</td><td>{eng(v['max'], 'N')}</td></tr>"
        for f, v in doc["forces"].items()
    )
    floor = doc.get("nmp_floor")
    note = ""
    if floor and floor["zeros"]:
        note = (
            "<p class='floor'>non-minimum-phase floor: e_eta RMS &ge; "
            f"{eng(floor['rms'], 'm')} for any causal forces from rest "
            f"(RHP zero {eng(floor['zeros'][0][0], '1/s')}, alignment "
            f"{floor['alignment'][0]:.3g}); this run "
            f"{eng(floor['achieved_rms'], 'm')}</p>"
        )
    return (
        f"<table class='t2'><tr><th>{doc.get('method', 'causal')} "
        f"solve</th><th>RMS</th><th>MAX</th></tr>{body}</table>{note}"
        + search_note({"design": doc})
        + actuators_html({"design": doc})
    )


def table1_html(params, design=None):
    kinds = {v.name: v.kind for v in design.dsm.variables} if design is not None else {}
    body = ""
    for n, r in params.items():
        u = KIND_UNIT.get(kinds.get(n, ""), "")
        mod = dsm_value(r)  # the optimizer's tolerance on a bound is that bound
        at = r.get("active")
        body += (
            f"<tr><td>{n}</td><td>{eng(r['original'], u, 4)}</td><td>"
            f"{eng(r['lower'], u, 4)}</td><td>{eng(r['upper'], u, 4)}</td>"
            f"<td>{eng(mod, u, 4)}{' <small>(at ' + at + ')</small>' if at else ''}</td><td>"
            f"{eng(r['paper_modified'], u, 4)}</td></tr>"
        )
    return (
        "<table class='t1'><tr><th>Table 1 (absolute values)</th><th>original</th><th>lower "
        "bound</th><th>upper bound</th>"
        f"<th>modified</th><th>paper</th></tr>{body}</table>"
    )


def search_note(docs: dict) -> str:
    """How each shown run's fictitious output (Eqs. 8-9) was made, from its stored document:
    the zeros assigned in closed form (kept, moved, infinite), or the fallback and why."""
    parts = []
    for name, doc in docs.items():
        rd = (doc or {}).get("internal_dynamics", {}).get("redefinition", {})
        if "zeros" not in rd:  # a document from before these were recorded: nothing to say
            continue
        if rd.get("fallback"):
            how = f"the collocated fallback, after {rd['fallback']}"
        elif rd["zeros"]:
            kinds = [z["kind"] for z in rd["zeros"]]
            how = (
                f"zeros assigned in closed form ({kinds.count('kept')} kept, "
                f"{kinds.count('moved')} moved, {kinds.count('infinite')} infinite)"
            )
        else:
            how = "the exact output (no redefinition needed)"
        if rd.get("cached"):
            how += ", from the cache: the same result"
        parts.append(f"{name}: {escape(how)}")
    if not parts:
        return ""
    return "<p class='search-note'>Fictitious output: " + "; ".join(parts) + ".</p>"


def actuators_html(docs: dict) -> str:
    """Each actuator's stroke, peak force and mean power against its ratings, for every
    design of ``docs`` (name -> stored solve document); "" for runs stored without them."""

    def share(x):
        return "not rated" if x is None else f"{100 * x:.1f} %"

    def by(a):  # a rating that is the model's force bound, not the actuator's own, says so
        return " (force bound)" if a.get("force_rated_by") == "force bound" else ""

    body = ""
    for name, doc in docs.items():
        for f, a in (doc or {}).get("actuators", {}).items():
            over = [
                w
                for w, x in (("stroke", a["stroke_share"]), ("force", a["force_share"]))
                if x is not None and x > 1.0
            ]
            flag = f" <b class='over'>over the {' and '.join(over)} rating</b>" if over else ""
            body += (
                f"<tr><td>{escape(name)}</td><td>{escape(f)} ({escape(a['actuator'])})</td>"
                f"<td>{eng(a['stroke'], 'm')}</td><td>{eng(a['max_stroke'], 'm')}</td>"
                f"<td>{share(a['stroke_share'])}</td><td>{eng(a['peak_force'], 'N')}</td>"
                f"<td>{eng(a['max_force'], 'N')}{by(a)}</td><td>{share(a['force_share'])}</td>"
                f"<td>{eng(a['mean_power'], 'W')}{flag}</td></tr>"
            )
    if not body:
        return ""
    return (
        "<h4>Actuators: stroke and peak force over the run against their ratings, mean power "
        "over the last period</h4><table class='t2 actuators-table'><tr><th>design</th>"
        "<th>force</th><th>stroke</th><th>rating</th><th>share</th><th>peak force</th>"
        "<th>rating</th><th>share</th><th>mean power</th></tr>"
        f"{body}</table>"
    )
