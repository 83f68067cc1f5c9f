"""The feeder's own fields: supports, actuators and nodal masses, and the model file in and out.

Each row's widgets come from the field definitions of its record (``Support``, ``Actuator``:
type, unit, bounds, help), as the sidebar's settings do; the row's name is its key (the DSM's
variables name it) and is not edited here.  The nodal masses get one field per node: a new
N_b regenerates them (``DesignState._renode``).  The model is downloaded as the TOML the
worker runs, and a TOML file uploaded goes through the model loader's checks.
"""

from __future__ import annotations

import io

import panel as pn

from ..modelfile import ModelFileError, loads_model
from ..solver.model.schema import DesignError, settings_fields
from ..solver.model.structure import Actuator, Support
from .state import field_label

__all__ = ["DesignEditor", "ROW_CLASSES"]

#: state list -> (record class, css prefix of its widgets, title)
ROW_CLASSES = {
    "supports": (Support, "sup", "Supports"),
    "actuators": (Actuator, "act", "Actuators"),
}
MAX_UPLOAD = 1_000_000  # bytes; the loader's own text limits apply after this
OUTLINE = {"outline": "2px solid #d62728", "outline-offset": "1px"}
CLEAR = {"outline": "none", "outline-offset": "0px"}


def _label(f) -> str:
    """A record field's label with its unit (``stiffness [N/m]``)."""
    md = f.metadata
    if md["label"]:
        return field_label(f)
    name = f.name.replace("_deg", "").replace("_", " ")  # the unit says degrees
    return f"{name} [{md['unit']}]" if md["unit"] else name


def _widget(f, value, css: str):
    """The widget of one record field, from its definition."""
    md = f.metadata
    kw = {"label": _label(f), "description": md["help"] or None, "css_classes": [css]}
    if md["choices"]:
        return pn.widgets.Select(options=list(md["choices"]), value=value, width=95, **kw)
    if md["type"] == "integer":
        return pn.widgets.IntInput(value=value, width=80, **kw)
    # an optional number (a rating) may be empty: None, not rated
    return pn.widgets.FloatInput(value=None if value is None else float(value), width=140, **kw)


def _lazy_card(content, title: str, css: str):
    """A collapsed card that shows ``content`` once opened: a page's load builds none of the
    browser's models of what it holds (the widgets themselves, and their values, exist from
    the start)."""
    card = pn.Card(title=title, collapsed=True, sizing_mode="stretch_width", css_classes=[css])

    def opened(event):
        if not event.new and not card.objects:
            card.objects = [content]

    card.param.watch(opened, "collapsed")
    return card


class DesignEditor:
    """The supports, actuators and nodal masses of ``state``; ``on_model(design, name)`` takes
    a model file uploaded (already checked by the loader)."""

    def __init__(self, state, on_model):
        self.state, self.on_model = state, on_model
        self.widgets = {}  # design field name (``actuators.a1.mass``, ``nodal_masses[2]``)
        self._syncing = False
        self.rows = {key: pn.Column(sizing_mode="stretch_width") for key in ROW_CLASSES}
        self.masses = pn.FlexBox(flex_wrap="wrap", css_classes=["nodal-masses"])
        self.download = pn.widgets.FileDownload(
            callback=self._model_file,
            filename=f"{state.model_name}.toml",
            label="Download model (TOML)",
            css_classes=["model-download"],
            embed=False,
        )
        self.upload = pn.widgets.FileInput(accept=".toml", css_classes=["model-upload"], width=230)
        self.upload.param.watch(self._uploaded, "value")
        self.message = pn.pane.Alert(
            "", alert_type="danger", visible=False, css_classes=["model-message"]
        )
        self._rebuild()
        self._built = self._shape()
        state.param.watch(self._changed, ["supports", "actuators", "nodal_masses"])
        state.param.watch(self._outline, ["errors"])
        state.param.watch(self._downloadable, ["valid", "model_name"])
        self._outline()

    def panel(self):
        """The editor's cards and the model file's row."""
        cards = [
            _lazy_card(self.rows[key], title, f"{prefix}-card")
            for key, (_, prefix, title) in ROW_CLASSES.items()
        ]
        cards.append(_lazy_card(self.masses, "Nodal masses [kg]", "nm-card"))
        return pn.Column(
            pn.pane.Markdown("### Model file"),
            pn.Row(self.download, self.upload),
            self.message,
            *cards,
            sizing_mode="stretch_width",
        )

    # ---------------------------------------------------------------- widgets
    def _rebuild(self):
        """One group of widgets per row and one field per node, from the state's lists."""
        self.widgets = {}
        for key, (cls, prefix, _) in ROW_CLASSES.items():
            groups = []
            for i, row in enumerate(getattr(self.state, key)):
                items = []
                for f in settings_fields(cls):
                    if f.name == "name":
                        continue
                    if f.name == "node" and row.get("direction") == "x":
                        continue  # x_t is not at a node
                    w = _widget(f, row.get(f.name), f"{prefix}-{row['name']}-{f.name}")
                    w.param.watch(
                        lambda e, k=key, i=i, c=f.name: self._edit(k, i, c, e.new), "value"
                    )
                    self.widgets[f"{key}.{row['name']}.{f.name}"] = w
                    items.append(w)
                groups.append(
                    pn.Column(
                        pn.pane.HTML(f"<b>{row['name']}</b>", margin=(0, 5)),
                        pn.FlexBox(*items, flex_wrap="wrap", align_items="end"),
                        sizing_mode="stretch_width",
                    )
                )
            self.rows[key].objects = groups
        items = []
        for n, m in enumerate(self.state.nodal_masses, start=1):
            w = pn.widgets.FloatInput(
                value=float(m), label=f"m_{n} [kg]", width=95, css_classes=[f"nm-{n}"]
            )
            w.param.watch(lambda e, n=n: self._edit_mass(n, e.new), "value")
            self.widgets[f"nodal_masses[{n}]"] = w
            items.append(w)
        self.masses.objects = items

    def _shape(self):
        """What the widgets are made for: the rows (and a support's direction), the nodes."""
        st = self.state
        return (
            [(r["name"], r.get("direction")) for r in st.supports],
            [r["name"] for r in st.actuators],
            len(st.nodal_masses),
        )

    def _changed(self, *_):
        """The state's lists changed (a load, a new N_b): new widgets if their rows did,
        otherwise the widgets show the new values."""
        if self._syncing:
            return
        if self._shape() != self._built:
            self._built = self._shape()
            self._rebuild()
        else:
            self._syncing = True
            try:
                for key in ROW_CLASSES:
                    for row in getattr(self.state, key):
                        for col, v in row.items():
                            w = self.widgets.get(f"{key}.{row['name']}.{col}")
                            if w is not None and w.value != v:
                                w.value = v
                for n, m in enumerate(self.state.nodal_masses, start=1):
                    w = self.widgets[f"nodal_masses[{n}]"]
                    if w.value != m:
                        w.value = float(m)
            finally:
                self._syncing = False
        self._outline()

    def _edit(self, key, i, col, value):
        """A row's field edited: the state's rows with that one value changed."""
        if self._syncing:
            return
        rows = [dict(r) for r in getattr(self.state, key)]
        if rows[i].get(col) == value:
            return
        rows[i][col] = value
        self._syncing = True
        try:
            setattr(self.state, key, rows)
        finally:
            self._syncing = False
        if col == "direction":  # a support on x_t has no node field, on y or phi one
            self._built = self._shape()
            self._rebuild()

    def _edit_mass(self, n, value):
        """Node ``n``'s mass edited."""
        if self._syncing:
            return
        masses = list(self.state.nodal_masses)
        masses[n - 1] = value
        self._syncing = True
        try:
            self.state.nodal_masses = masses
        finally:
            self._syncing = False

    def _outline(self, *_):
        """Each field the design's check names outlined; a fixed one cleared."""
        errs = self.state.errors
        for name, w in self.widgets.items():
            w.styles = OUTLINE if name in errs else CLEAR

    # ------------------------------------------------------------- model file
    def _downloadable(self, *_):
        """The download: off while a field is bad; named after the model."""
        self.download.disabled = not self.state.valid
        self.download.filename = f"{self.state.model_name}.toml"

    def _model_file(self):
        """The edited design as the worker runs it (nothing while a field is bad)."""
        if not self.state.validate():
            return io.StringIO("")
        return io.StringIO(self.state.model_text())

    def _uploaded(self, event):
        """A model file chosen on the page: loaded with the loader's checks; a bad one is
        named in one line and changes nothing."""
        name = self.upload.filename or "uploaded.toml"
        data = event.new
        if data is None:
            return
        try:
            if len(data) > MAX_UPLOAD:
                raise ValueError(f"{len(data)} bytes is more than a model file may have")
            text = data.decode("utf-8")
            design = loads_model(text, name)
        except UnicodeDecodeError:
            self._say(f"{name}: not a text file (UTF-8)")
            return
        except (ModelFileError, DesignError, ValueError, TypeError) as exc:
            text = str(exc) if str(exc).startswith(name) else f"{name}: {exc}"
            self._say(" ".join(text.split()))  # one line, whatever the reason's layout
            return
        self._say("")
        self.on_model(design, name)

    def _say(self, text: str):
        """Show (or with "" clear) the upload's one-line error."""
        self.message.object = text
        self.message.visible = bool(text)
