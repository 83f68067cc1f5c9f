"""The sidebar's design editor over the DesignState: settings, outputs, Omega and Table 1."""

from __future__ import annotations

import panel as pn
import param

from ..solver.model.structure import coordinate_labels
from .state import FIELD_ATTRS, SIDEBAR, STATE_FIELDS, field_label
from .tables import KIND_UNIT

__all__ = ["Sidebar"]


def _sidebar_widget(p: param.Parameter, name: str) -> dict:
    """The sidebar widget of a setting: its label with unit and its help come from the
    parameter (``app.state``, from the field's definition).  Numbers are typed in, unclamped:
    a value out of bounds is kept and named at its field by the design's check."""
    kw = {"css_classes": [f"f-{name}"]}
    if isinstance(p, param.Integer):
        kw.update(type=pn.widgets.IntInput, start=None, end=None)
    elif isinstance(p, param.Number):
        kw.update(type=pn.widgets.FloatInput, start=None, end=None)
    return kw


class Sidebar:
    """The design's fields (``params``: the settings marked ui="sidebar"), the imposed outputs,
    Omega and Table 1; each bad field outlined and listed in ``errors``."""

    def __init__(self, state):
        self.state = st = state
        self.params = pn.Param(
            st,
            parameters=SIDEBAR,
            show_name=False,
            sizing_mode="stretch_width",
            widgets={n: _sidebar_widget(st.param[n], n) for n in SIDEBAR},
        )
        self.outputs_w = pn.widgets.MultiChoice(
            label="Imposed outputs (Eq. 5)",
            options=list(st._base.labels),
            value=list(st.outputs),
            css_classes=["outputs"],
        )
        self.outputs_w.param.watch(lambda e: setattr(st, "outputs", list(e.new)), "value")
        self.omega_w = pn.widgets.TextInput(
            label=field_label(next(f for t, f in STATE_FIELDS if t == "dsm" and f.name == "omega")),
            value=self._omega_text(),
            css_classes=["omega"],
        )
        self.omega_w.param.watch(self._edit_omega, "value")
        self.table1 = pn.Column(name="Table 1")
        self.build_table1()
        self.errors = pn.pane.Alert(
            "", alert_type="danger", visible=False, css_classes=["field-errors"]
        )
        st.param.watch(self.show_errors, ["errors"])
        st.param.watch(self._show_outputs, ["outputs", "elements", "actuators"])
        self.show_errors()

    def panel(self, *extra):
        """The sidebar's column, with ``extra`` panes between the settings and Table 1."""
        return pn.Column(
            pn.pane.Markdown("### Design"),
            self.outputs_w,
            self.params,
            *extra,
            pn.pane.Markdown("### Table 1: DSM bounds and weights"),
            self.omega_w,
            self.table1,
        )

    def _omega_text(self):
        """Omega as the text field shows it."""
        return ", ".join(f"{w:g}" for w in self.state.omega)

    def build_table1(self):
        """The sidebar's Table 1: bounds as changes from the original value, and Lambda."""
        self.table1_inputs = []
        rows = [
            pn.pane.HTML(
                "<p class='t1-note'>Bounds are <b>changes from the original</b> value (its unit "
                "beside the name); "
                "the results' Table 1 shows absolute values.</p>",
                sizing_mode="stretch_width",
            ),
            pn.Row(
                pn.pane.HTML("<b>variable</b>", width=80),
                pn.pane.HTML("<b>lower change</b>", width=100),
                pn.pane.HTML("<b>upper change</b>", width=100),
                pn.pane.HTML("<b>Lambda [-]</b>", width=85),
            ),
        ]
        for i, v in enumerate(self.state.dsm_table):
            lo = pn.widgets.FloatInput(
                value=float(v["lower"]), width=100, css_classes=[f"t1-{v['name']}-lower"], label=""
            )
            hi = pn.widgets.FloatInput(
                value=float(v["upper"]), width=100, css_classes=[f"t1-{v['name']}-upper"], label=""
            )
            w = pn.widgets.FloatInput(
                value=float(v["weight"]), width=85, css_classes=[f"t1-{v['name']}-weight"], label=""
            )
            for col, wid in (("lower", lo), ("upper", hi), ("weight", w)):
                wid.param.watch(lambda e, i=i, col=col: self._edit_row(i, col, e.new), "value")
            self.table1_inputs.append((lo, hi, w))
            rows.append(
                pn.Row(
                    pn.pane.HTML(
                        f"{v['name']} <small>[{KIND_UNIT.get(v['kind'], '')}]</small>", width=80
                    ),
                    lo,
                    hi,
                    w,
                )
            )
        self.table1.objects = rows

    def _show_outputs(self, *_):
        """The outputs' choices are the coordinates of the edited mesh (a new N_b renames
        them); the chosen ones are the state's."""
        st = self.state
        if isinstance(st.elements, int) and st.elements >= 1:
            labels = list(coordinate_labels(st.elements, len(st.actuators)))
            if self.outputs_w.options != labels:
                self.outputs_w.options = labels
        if self.outputs_w.value != list(st.outputs):
            self.outputs_w.value = list(st.outputs)

    def sync_widgets(self):
        """Show the state's values in the widgets that are not ``pn.Param``'s (after a load)."""
        st = self.state
        self.outputs_w.options = list(st._base.labels)
        self.outputs_w.value = list(st.outputs)
        self.omega_w.value = self._omega_text()
        if [r["name"] for r in st.dsm_table] != [
            lo.css_classes[0][3:-6] for lo, _, _ in self.table1_inputs
        ]:
            self.build_table1()
        for v, (lo, hi, w) in zip(st.dsm_table, self.table1_inputs, strict=True):
            lo.value, hi.value, w.value = float(v["lower"]), float(v["upper"]), float(v["weight"])

    def _edit_omega(self, event):
        """Omega from its text field; a bad list is named at the field."""
        try:
            values = [float(x) for x in event.new.replace(";", ",").split(",") if x.strip()]
        except ValueError:
            self.state.set_input_error(
                "dsm.omega", f"{event.new!r} is not a list of numbers separated by commas"
            )
            return
        # validated even when the values are the ones before the error (no change event then)
        self.state.set_input_error("dsm.omega", None)
        self.state.omega = values

    def _edit_row(self, i, col, value):
        """A Table 1 cell edited: the state's rows with that one value changed."""
        rows = [dict(r) for r in self.state.dsm_table]
        if rows[i][col] == value:
            return
        rows[i][col] = value
        self.state.dsm_table = rows

    def show_errors(self, *_):
        """The state's errors listed and each bad field outlined; a fixed field's cleared."""
        errs = self.state.errors
        self.errors.object = "<br>".join(
            # the field's label, then its key in the model file (where a TOML edit goes)
            f"<b>{self.state.describe(k)}</b> <small>({k})</small>: {v}"
            for k, v in errs.items()
        )
        self.errors.visible = bool(errs)
        bad_attrs = {
            FIELD_ATTRS.get(k, "omega" if k.startswith("dsm.omega") else None) for k in errs
        }
        outline = {"outline": "2px solid #d62728", "outline-offset": "1px"}
        # cleared by explicit values: an emptied style may leave the old one on the element
        clear = {"outline": "none", "outline-offset": "0px"}
        for n in SIDEBAR:
            wid = self.params._widgets.get(n)
            if wid is not None:
                wid.styles = outline if n in bad_attrs else clear
        self.outputs_w.styles = outline if "outputs" in bad_attrs else clear
        self.omega_w.styles = outline if "omega" in bad_attrs else clear
        for v, (lo, hi, w) in zip(self.state.dsm_table, self.table1_inputs, strict=False):
            for col, wid in (("lower", lo), ("upper", hi), ("weight", w)):
                wid.styles = outline if f"dsm.variables.{v['name']}.{col}" in errs else clear
