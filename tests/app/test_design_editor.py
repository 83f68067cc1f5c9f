"""The feeder's own fields on the page: rows from the field definitions, a new N_b, the model
file downloaded and uploaded (no browser)."""

from pathlib import Path

import pytest

from workbench.app.renode import relabel, renode, renoded

ROOT = Path(__file__).resolve().parents[2]
MODEL = ROOT / "models" / "paper-feeder.toml"


@pytest.mark.parametrize("old,new", [(4, 8), (4, 6), (8, 4), (4, 3), (4, 4)])
def test_a_node_moves_to_the_nearest_place_on_the_new_mesh(old, new):
    for n in range(1, old + 2):
        x, m = (n - 1) / old, renode(n, old, new)
        assert 1 <= m <= new + 1
        # nearest: no other node of the new mesh is closer to the old place
        dist = [abs((k - 1) / new - x) for k in range(1, new + 2)]
        assert abs(dist[m - 1] - min(dist)) <= 1e-12
    assert relabel("phi5", old, new) == f"phi{renode(5, old, new)}" and relabel("xt", 4, 8) == "xt"


def test_a_finer_mesh_keeps_masses_places_and_every_coordinate_of_interest():
    values = {
        "supports": [{"name": "kl", "node": 1}, {"name": "kx", "node": None}],
        "actuators": [{"name": "a1", "node": 3}],
        "nodal_masses": [1.0, 0.0, 2.5, 0.0, 4.0],
        "outputs": ["y3", "xt"],
        "interest": ["y1", "y2", "y3", "y4", "y5", "phi1", "phi2", "phi3", "phi4", "phi5", "xt"],
        "dsm_table": [{"name": "m3", "kind": "nodal_mass", "target": 3}, {"name": "kx"}],
    }
    out = renoded(values, 4, 8)
    assert [r["node"] for r in out["supports"]] == [1, None]
    assert out["actuators"][0]["node"] == 5 and out["outputs"] == ["y5", "xt"]
    assert out["nodal_masses"] == [1.0, 0, 0, 0, 2.5, 0, 0, 0, 4.0]
    assert out["interest"] == [f"y{i}" for i in range(1, 10)] + [
        f"phi{i}" for i in range(1, 10)
    ] + ["xt"]
    assert out["dsm_table"][0]["target"] == 5 and out["dsm_table"][1] == {"name": "kx"}
    # a coarser one: masses meeting at a node add up (the total stays)
    back = renoded(values, 4, 2)
    assert sum(back["nodal_masses"]) == sum(values["nodal_masses"])
    assert len(back["nodal_masses"]) == 3


@pytest.fixture
def page(tmp_path):
    from workbench.app.dashboard import DashboardSession

    d = DashboardSession(MODEL, tmp_path)
    d.layout()
    yield d
    d.close()


def test_every_row_field_has_its_definitions_label_and_unit(page):
    w = page.editor.widgets
    assert w["actuators.a1.mass"].label == "mass [kg]" and w["actuators.a1.mass"].value == 23.0
    assert w["actuators.a2.throw_angle_deg"].label == "throw angle [deg]"
    assert "leaf-spring" in w["actuators.a3.stiffness"].description
    assert w["supports.kr.node"].value == 5 and "supports.kx.node" not in w  # x_t: no node
    assert [w[f"nodal_masses[{n}]"].label for n in (1, 5)] == ["m_1 [kg]", "m_5 [kg]"]


def test_a_new_beam_element_count_regenerates_the_nodal_fields_and_builds(page):
    st = page.state
    st.elements = 8
    assert st.valid, st.errors
    assert len(page.editor.masses.objects) == 9 and "nodal_masses[9]" in page.editor.widgets
    d = st.to_design()
    assert d.beam.elements == 8 and len(d.nodal_masses) == 9
    assert [a.node for a in d.actuators] == [3, 5, 7] and d.outputs == ("y3", "y7", "xt")
    assert page.sidebar.outputs_w.value == ["y3", "y7", "xt"]
    assert "y9" in page.sidebar.outputs_w.options
    # a mass edited at a new node reaches the design
    page.editor.widgets["nodal_masses[9]"].value = 1.5
    assert st.to_design().nodal_masses[8] == 1.5


def test_a_bad_row_field_is_outlined_named_and_cleared_when_fixed(page):
    w = page.editor.widgets["supports.kl.node"]
    w.value = 20
    assert page.state.errors == {
        "supports.kl.node": "node 20 does not exist (the tray has 5 nodes)"
    }
    assert "solid" in w.styles["outline"] and "Support kl, node" in page.sidebar.errors.object
    assert page.editor.download.disabled
    w.value = 1
    assert page.state.errors == {} and w.styles["outline"] == "none"
    assert not page.editor.download.disabled


def test_a_collapsed_card_holds_its_fields_once_opened_with_what_was_edited_meanwhile(page):
    """A page's load builds no model of a collapsed card's fields; opened, the card shows the
    editor's own widgets, with an edit (a new N_b) made while it was closed."""
    import panel as pn

    cards = {c.css_classes[0]: c for c in page.editor.panel() if isinstance(c, pn.Card)}
    assert set(cards) == {"sup-card", "act-card", "nm-card"}
    assert all(c.collapsed and not c.objects for c in cards.values())
    page.state.elements = 6  # seven nodal fields, while the card is closed
    cards["nm-card"].collapsed = False
    assert cards["nm-card"].objects == [page.editor.masses]
    assert len(page.editor.masses.objects) == 7
    cards["act-card"].collapsed = False
    mass = page.editor.widgets["actuators.a2.mass"]
    assert cards["act-card"].objects == [page.editor.rows["actuators"]]
    assert any(w is mass for w in page.editor.rows["actuators"].select(pn.widgets.FloatInput))
    cards["act-card"].collapsed = True  # closed again: the fields stay for the next opening
    cards["act-card"].collapsed = False
    assert cards["act-card"].objects == [page.editor.rows["actuators"]]
    assert cards["sup-card"].objects == []  # never opened


def test_the_model_downloads_as_the_design_and_an_upload_is_checked(page, tmp_path):
    from workbench.modelfile import loads_model

    page.editor.widgets["actuators.a2.mass"].value = 30.0
    text = page.editor._model_file().getvalue()
    assert loads_model(text, "downloaded") == page.state.to_design()
    up = page.editor.upload
    for data, words in (
        (b"\xff\xfe\x00", "bad.toml: not a text file (UTF-8)"),
        (b"[beam\n", "bad.toml"),
        (MODEL.read_bytes().replace(b"mass = 23.0", b"mass = -1.0", 1), "mass"),
    ):
        up.filename, up.value = "bad.toml", data
        msg = page.editor.message.object
        assert page.editor.message.visible and words in msg and "\n" not in msg, msg
        assert page.state.actuators[1]["mass"] == 30.0  # nothing changed
    page.editor.widgets["actuators.a2.mass"].value = 40.0
    page.state.elements = 6
    up.filename, up.value = "good.toml", text.encode()
    assert not page.editor.message.visible
    assert page.state.elements == 4 and len(page.editor.masses.objects) == 5
    assert page.state.actuators[1]["mass"] == 30.0
    assert page.editor.widgets["actuators.a2.mass"].value == 30.0
    assert "Loaded the model" in page.run_panel.status.object
    assert page.state.to_design() == loads_model(text, "downloaded")
