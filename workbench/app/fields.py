"""Which settings the dashboard edits: a sidebar widget or a view of the state's own.

The solver's settings (``solver.model.schema.setting``) define each field once: type,
default, unit, bounds, label and help.  What only the dashboard needs is kept here, keyed by
the setting's name (``table.field``): where it is edited, and the state's attribute when it
is not the field's name.
"""

from __future__ import annotations

__all__ = ["EDITED"]

#: setting name -> (``"sidebar"``: a widget of the sidebar, or ``"state"``: edited by the
#: state with a widget of its own; the state's attribute, None: the field's name)
EDITED: dict[str, tuple[str, str | None]] = {
    "beam.elements": ("sidebar", None),
    "beam.length": ("sidebar", None),
    "beam.EI": ("sidebar", None),
    "beam.rhoA": ("sidebar", None),
    "damping.alpha": ("sidebar", None),
    "damping.beta": ("sidebar", None),
    "reference.kind": ("state", "ref_kind"),
    "reference.frequency_hz": ("sidebar", None),
    "reference.rise_fraction": ("sidebar", None),
    "reference.amplitude": ("sidebar", None),
    "reference.throw_angle_deg": ("sidebar", "ref_throw_angle_deg"),
    "reference.harmonics_count": ("sidebar", "n_harmonics"),
    "reference.static": ("sidebar", "ref_static"),
    "reference.soft_start_periods": ("sidebar", None),
    "redefinition.mode": ("sidebar", "red_mode"),
    "redefinition.sigma": ("sidebar", None),
    "redefinition.max_pole": ("sidebar", None),
    "redefinition.harmonics": ("sidebar", "red_harmonics"),
    "redefinition.min_damping": ("sidebar", None),
    "simulation.duration": ("sidebar", None),
    "simulation.ts": ("sidebar", None),
    "simulation.integrator": ("sidebar", None),
    "simulation.hold": ("sidebar", None),
    "dsm.omega": ("state", None),
    "dsm.max_floor_ratio": ("sidebar", None),
    "yardsticks.force_bound": ("sidebar", None),
}
