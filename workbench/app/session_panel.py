"""The session panel: save the page's runs into a session, open one, list and delete its runs."""

from __future__ import annotations

from pathlib import Path

import panel as pn

from ..modelfile import loads_model
from ..sessions import (
    SessionError,
    append_runs,
    delete_run,
    list_sessions,
    load_session,
    session_path,
)

__all__ = ["SessionPanel"]


class SessionPanel:
    """Sessions of ``sessions_root`` (and the shipped ones of ``shipped_root``, read-only) for
    ``state``'s page.  ``results`` shows an opened session's runs, ``load(design)`` puts a
    design into every field; ``status`` is the page's status line, ``notify`` writes the
    notice."""

    def __init__(self, state, results, load, status, notify, sessions_root, shipped_root=None):
        self.state, self.results, self.load = state, results, load
        self.status, self.notify = status, notify
        self.sessions_root = Path(sessions_root)
        self.shipped_root = Path(shipped_root) if shipped_root is not None else None
        # (RunRecord, model text it was computed with) of every run since the last save, in order
        self.pending = []
        self.opened = None  # (root, name) of the session this page opened or saved
        self.session_runs = []  # the runs of the open (or just saved) session, in order
        self.on_runs = lambda: None  # told when the runs of the page or the session change
        self.session_name = pn.widgets.TextInput(
            label="Session name", value="my-study", css_classes=["session-name"], width=210
        )
        self.save_btn = pn.widgets.Button(label="Save session", css_classes=["session-save"])
        self.save_btn.on_click(lambda e: self.save())
        self.open_select = pn.widgets.Select(
            label="Saved sessions",
            options=self._session_options(),
            css_classes=["session-select"],
            width=230,
        )
        self.open_btn = pn.widgets.Button(label="Open session", css_classes=["session-open"])
        self.open_btn.on_click(lambda e: self.open())
        self.runs_select = pn.widgets.Select(
            label="Runs of the open session", options={}, css_classes=["session-runs"], width=300
        )
        self.delete_run_btn = pn.widgets.Button(
            label="Delete run", css_classes=["session-delete-run"], disabled=True
        )
        self.delete_run_btn.on_click(lambda e: self.delete_run())

    def say(self, text: str) -> None:
        """Put ``text`` on the status line."""
        self.status.object = text

    def add(self, record, model_text) -> str:
        """Keep a finished run of this page until the next save; its label on the page."""
        self.pending.append((record, model_text))
        self.on_runs()
        return f"unsaved run {len(self.pending)} of this page"

    def runs(self) -> dict:
        """label -> (kind, record, model text) of every run on hand: the open session's,
        then this page's unsaved ones, in order."""
        out = {f"{r.id} {r.kind}": (r.kind, r.record, r.model_text) for r in self.session_runs}
        for i, (rec, text) in enumerate(self.pending, start=1):
            out[f"unsaved {i} {rec.kind}"] = (rec.kind, rec, text)
        return out

    def row(self):
        """The panel's widgets in a row that wraps."""
        return pn.FlexBox(
            self.session_name,
            self.save_btn,
            self.open_select,
            self.open_btn,
            self.runs_select,
            self.delete_run_btn,
            flex_wrap="wrap",
            align_items="end",
        )

    def _session_options(self):
        """Label -> (root, name): the user's sessions, then the shipped ones not shadowed."""
        opts = {
            r["name"]: (str(self.sessions_root), r["name"])
            for r in list_sessions(self.sessions_root)
            if r.get("ok")
        }
        if (
            self.shipped_root is not None
            and self.shipped_root.resolve() != self.sessions_root.resolve()
        ):
            for r in list_sessions(self.shipped_root):
                if r.get("ok") and r["name"] not in opts:
                    opts[f"{r['name']} (shipped)"] = (str(self.shipped_root), r["name"])
        return opts

    def save(self):
        """Save the sidebar's design and this page's unsaved runs (each with its own design)
        into the named session; a refusal or failure is said on the status line."""
        self.notify("")
        name = self.session_name.value.strip()
        if self._shadows_shipped(name):
            self.say(
                f"Not saved: {name!r} is the name of a session shipped with the workbench, "
                f"and a session of yours by that name would hide it; choose another name, "
                f"e.g. {name}-mine."
            )
            return
        if not self.state.validate():  # the session's model is the sidebar's: it must build
            bad = "; ".join(f"{k}: {v}" for k, v in self.state.errors.items())
            self.say(f"Not saved: fix the fields marked in red first ({bad}).")
            return
        try:
            path = session_path(self.sessions_root, name)
            text = self.state.model_text()
            # under the session's lock: re-read, append, save; the runs stay here until saved
            self.sessions_root.mkdir(parents=True, exist_ok=True)
            added, sess = append_runs(
                self.sessions_root,
                name,
                text,
                "dashboard",
                [r for r, _ in self.pending],  # each record keeps its settings (replay needs them)
                models=[m for _, m in self.pending],  # and the design it was computed with
                replace_model=self.opened == (str(self.sessions_root), name),
            )
            sess.runs = self._with_arrays(
                sess.runs, path, same=self.opened == (str(self.sessions_root), name)
            )
            saved = {id(r): run.id for (r, _), run in zip(self.pending, added, strict=True)}
            self.pending.clear()
            for kind, (_, rec) in list(self.results.shown_from.items()):
                if id(rec) in saved:
                    self.results.shown_from[kind] = (f"{saved[id(rec)]} of session {name}", rec)
            self.results.show_provenance()
            from .recording import record_session

            record_session(path)  # the .rrd beside the session (regenerable output)
        except (SessionError, OSError) as exc:
            self.say(f"Not saved: {exc}")
            return
        self.opened = (str(self.sessions_root), name)
        self._list_runs(sess)
        self.open_select.options = self._session_options()
        self.open_select.value = (str(self.sessions_root), name)  # the session just saved
        self.say(
            f"Saved session {name} in {self.sessions_root} (revision {sess.revision}, "
            f"{len(sess.runs)} run(s))."
        )

    def open(self):
        """Open the chosen session: every field from its design, then its runs on show."""
        self.notify("")
        if not self.open_select.value:
            self.say("No saved session to open.")
            return
        root, name = self.open_select.value
        try:
            sess = load_session(session_path(root, name))
            design = loads_model(sess.model_text, f"session {name}")
            texts = {r.id: self._canonical(r.model_text) for r in sess.runs}
        except (SessionError, ValueError) as exc:
            self.say(f"Cannot open: {exc}")
            return
        self.load(design)
        self.results.forget()
        for run in sess.runs:  # each run with its own design: a later design's runs replace
            self.results.show(run.kind, run.record, model_text=texts[run.id], label=run.id)
        self.results.mark_stale()
        self.opened = (str(root), name)
        self._list_runs(sess)
        # a shipped session's name is not the user's to save under (it would hide it)
        self.session_name.value = f"{name}-mine" if self._read_only() else name
        self.say(f"Opened session {name}: {len(sess.runs)} run(s), revision {sess.revision}.")

    def _with_arrays(self, runs, path, same: bool) -> list:
        """``runs`` as an append returns them (the runs saved before without their arrays), each
        with its arrays: those this page holds, else read from the session on disk."""
        held = {r.id: r for r in self.session_runs} if same else {}
        runs = [held.get(r.id, r) if r.array_shapes else r for r in runs]
        if any(r.array_shapes and not r.arrays for r in runs):  # runs another process saved
            on_disk = {r.id: r for r in load_session(path).runs}
            runs = [on_disk.get(r.id, r) if r.array_shapes and not r.arrays else r for r in runs]
        return runs

    @staticmethod
    def _canonical(text: str) -> str:
        """A model text as the page writes it (a run saved by the CLI or an older schema holds
        the model file's own text): equal designs then compare equal as texts."""
        from ..modelfile import dumps_model

        d = loads_model(text, "saved run")
        return dumps_model(d, samples_file=d.reference.samples_file or None)

    def _list_runs(self, sess):
        """The open session's runs, newest first, in the runs list."""
        self.runs_select.options = {
            f"{r.id} {r.kind} {r.status} {r.created}": r.id for r in reversed(sess.runs)
        }
        self.delete_run_btn.disabled = not sess.runs or self._read_only()
        self.session_runs = list(sess.runs)
        self.on_runs()

    def _shadows_shipped(self, name: str) -> bool:
        """Whether saving ``name`` in the user's folder would hide a shipped session."""
        if self.shipped_root is None or self.shipped_root.resolve() == self.sessions_root.resolve():
            return False
        return any(r["name"] == name for r in list_sessions(self.shipped_root))

    def _read_only(self) -> bool:
        """Whether the open session is a shipped one (saved only under another name)."""
        return (
            self.opened is not None
            and self.shipped_root is not None
            and Path(self.opened[0]).resolve() == self.shipped_root.resolve()
            and self.shipped_root.resolve() != self.sessions_root.resolve()
        )

    def delete_run(self):
        """Delete the chosen run of the open session on purpose, then show what is left."""
        if self.opened is None or not self.runs_select.value:
            self.say("Open a session and choose one of its runs first.")
            return
        if self._read_only():
            self.say("Shipped sessions are read-only: save it under your own name.")
            return
        root, name = self.opened
        rid = self.runs_select.value
        try:
            delete_run(root, name, rid)
        except SessionError as exc:
            self.say(f"Not deleted: {exc}")
            return
        self.open_select.options = self._session_options()
        self.open_select.value = (root, name)
        self.open()
        self.say(f"Deleted {rid} from session {name}. " + self.status.object)
