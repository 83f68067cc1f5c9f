"""The figures' names in words with their units, one place for the CLI, the page and recordings.

A run stores its figures under short keys (``last_max_e_yt``, ``rms_y2``, ``avg_rms_f``: the
keys of ``solver.analysis.robustness.table2_figures`` and of Table 2, SPEC §4); a person
reads them as "max e_yt, last period [µm]".  :func:`words` and :func:`unit` say what a key means,
:func:`label` puts the two together with the unit scaled to the values shown
(``format.scaled``), and :func:`axis_label` names a sweep's varied setting or physical
parameter with its unit.  Per-coordinate keys (``rms_<label>``, ``max_<label>``) are read
from their pattern, so a feeder of any size is covered.
"""

from __future__ import annotations

import re

from .format import scaled

__all__ = ["FIGURES", "KIND_UNITS", "axis_label", "axis_unit", "describe", "label", "unit", "words"]

#: key -> (words, SI unit) of the run-level figures (SPEC §4's Table 2 and the conveying rows)
FIGURES = {
    "max_e_yt": ("max e_yt", "m"),
    "max_e_eta": ("max e_eta", "m"),
    "max_e_yni": ("max e_yni", "m"),
    "max_e_phi": ("max e_phi", "deg"),
    "last_max_e_yt": ("max e_yt, last period", "m"),
    "last_max_e_eta": ("max e_eta, last period", "m"),
    "last_max_e_yni": ("max e_yni, last period", "m"),
    "last_max_e_phi": ("max e_phi, last period", "deg"),
    "rms_e_eta": ("e_eta RMS over the run", "m"),
    "floor_e_eta": ("e_eta RMS floor (RHP zero)", "m"),
    "static_offset_yt": ("max static offset y, steady", "m"),
    "avg_rms_f": ("average force RMS", "N"),
    "nonuniformity_rms": ("steady non-uniformity RMS", "m"),
    "conveying_mean_speed": ("conveying speed, mean", "m/s"),
    "conveying_spread": ("conveying speed spread", "m/s"),
    "conveying_relative_spread": ("conveying spread / mean", "%"),
    "conveying_max_flight": ("max flight height", "m"),
}
#: a DSM design variable's kind (``solver.model.design``) -> its unit (Table 1)
KIND_UNITS = {
    "actuator_mass": "kg",
    "nodal_mass": "kg",
    "actuator_stiffness": "N/m",
    "support_stiffness": "N/m",
    "EI": "N m²",
    "rhoA": "kg/m",
}
# per-coordinate and per-actuator figures: (pattern, words template, unit)
_PATTERNS = (
    (re.compile(r"(rms|max)_(phi\d+)"), "e_{1} {0}", "deg"),
    (re.compile(r"(rms|max)_(y\d+|xt|s\d+)"), "e_{1} {0}", "m"),
    (re.compile(r"(rms|max)_(f\d+)"), "force {1} {0}", "N"),
    (re.compile(r"conveying_speed_(node\d+)"), "conveying speed, {0}", "m/s"),
)
# the physical parameters' units by name (``solver.analysis.perturbation.physical_parameters``)
_PARAMETER_UNITS = {"EI": "N m²", "rhoA": "kg/m", "alpha": "1/s", "beta": "s"}
_ALIASES = {"frequency": "reference.frequency_hz", "amplitude": "reference.amplitude"}


def describe(key: str) -> tuple[str, str] | None:
    """(words, SI unit) of figure ``key``, None for a key the glossary does not know."""
    if key in FIGURES:
        return FIGURES[key]
    for pattern, template, u in _PATTERNS:
        m = pattern.fullmatch(key)
        if m:
            groups = [g.upper() if g in ("rms", "max") else g for g in m.groups()]
            return template.format(*groups), u
    return None


def words(key: str) -> str:
    """The figure's name in words (the key itself when unknown)."""
    d = describe(key)
    return key if d is None else d[0]


def unit(key: str) -> str:
    """The figure's SI unit ("" when unknown)."""
    d = describe(key)
    return "" if d is None else d[1]


def label(key: str, values=()) -> str:
    """``"max e_yt, last period [µm]"``: words and the unit, prefixed for ``values`` (SI when
    none are given)."""
    u = unit(key)
    if not u:
        return words(key)
    return f"{words(key)} [{scaled(values, u)[1] if len(values) else u}]"


def axis_label(name: str, design=None, values=()) -> str:
    """A sweep's varied name with its unit: ``"kx [kN/m]"``, ``"frequency [Hz]"``.

    ``name`` is a setting (``section.field``, or ``frequency``/``amplitude``) or a physical
    parameter of ``design`` (``EI``, ``kx``, ``ka2``, ``ma1``, ``m3``, ...)."""
    u = axis_unit(name, design)
    if not u:
        return name
    return f"{name} [{scaled(values, u)[1] if len(values) else u}]"


def axis_unit(name: str, design=None) -> str:
    """The SI unit of a sweep's varied name ("" when it has none or is unknown)."""
    full = _ALIASES.get(name, name)
    if "." in full:
        from .solver.model.design import TABLES
        from .solver.model.schema import settings_fields

        section, _, field = full.partition(".")
        cls = TABLES.get(section, (None, True))
        if cls[0] is None or cls[1]:
            return ""
        for f in settings_fields(cls[0]):
            if f.name == field:
                u = f.metadata.get("unit") or ""
                return "" if u == "-" else u
        return ""
    if name in _PARAMETER_UNITS:
        return _PARAMETER_UNITS[name]
    if design is None:
        return ""
    from .solver.analysis.perturbation import physical_parameters

    try:
        group = physical_parameters(design).get(name, (None, None))[1]
    except ValueError:
        return ""
    return {"stiffness": "N/m", "mass": "kg"}.get(group, "")
