"""Figure tabs built when first opened: a tab's Bokeh figures are made and sent only when seen."""

from __future__ import annotations

import panel as pn

__all__ = ["FigureTabs"]


class FigureTabs:
    """The figure tabs (``plots``); ``seen()`` says whether they are on the page at all."""

    def __init__(self, seen=lambda: True):
        self.seen = seen
        self.plots = pn.Tabs(
            dynamic=False,
            sizing_mode="stretch_width",
            tabs_location="left",
            css_classes=["figure-tabs"],
        )
        self._builders = {}  # id(placeholder column) -> builder of a tab not yet opened
        self.plots.param.watch(self.build_shown, "active")

    def set(self, tabs):
        """Put ``tabs`` -- ``(name, pane)`` or ``(name, builder)`` -- in the figure tabs.  A
        builder's tab holds an empty column until it is first opened (and the tabs are seen):
        only then are its Bokeh figures built and sent to the page."""
        items = []
        builders = {}
        for name, obj in tabs:
            if callable(obj) and not isinstance(obj, pn.viewable.Viewable):
                holder = pn.Column(sizing_mode="stretch_width", css_classes=["lazy-figure"])
                builders[id(holder)] = obj
                obj = holder
            elif id(obj) in self._builders:  # a tab kept from before, still unbuilt
                builders[id(obj)] = self._builders[id(obj)]
            items.append((name, obj))
        self._builders = builders
        self.plots[:] = items
        if self.plots.active >= len(items):
            self.plots.active = 0
        self.build_shown()

    def items(self):
        """``(name, pane)`` of every tab, in order."""
        return list(zip(self.plots._names, self.plots.objects, strict=False))

    def build_shown(self, *_):
        """Build the figure tab on show, if it is still a placeholder (``set``)."""
        if not self.seen() or not self.plots.objects:
            return
        self._fill(self.plots.objects[min(self.plots.active, len(self.plots.objects) - 1)])

    def _fill(self, holder) -> None:
        """Fill a placeholder tab with its figures; a builder that fails leaves a one-line
        message in the tab (and is tried again when the tab is next opened)."""
        builder = self._builders.get(id(holder))
        if builder is None:
            return
        try:
            holder.objects = [builder()]
        except Exception as exc:  # noqa: BLE001 (a figure that cannot be drawn says so)
            holder.objects = [
                pn.pane.HTML(
                    f"<p class='figure-error'>This figure could not be drawn from the stored "
                    f"run: {type(exc).__name__}: {exc}</p>",
                    sizing_mode="stretch_width",
                )
            ]
            return
        self._builders.pop(id(holder), None)

    def build_all(self):
        """Build every figure tab now (headless use: exports, tests)."""
        for holder in list(self.plots.objects):
            self._fill(holder)
