"""The result tables' HTML from stored documents (no browser)."""

from workbench.app.tables import actuators_html
from workbench.format import eng


def test_each_actuator_against_its_ratings_and_an_unrated_one_says_so():
    rated = {
        "actuator": "a1",
        "stroke": 0.012,
        "max_stroke": 0.02,
        "stroke_share": 0.6,
        "peak_force": 1.5e5,
        "max_force": 1.0e5,
        "force_share": 1.5,
        "mean_power": 1.13e4,
    }
    free = {**rated, "actuator": "a2", "max_stroke": None, "stroke_share": None}
    free.update(max_force=None, force_share=None)
    html = actuators_html({"modified": {"actuators": {"f1": rated, "f2": free}}})
    r1 = html.split("f1 (a1)")[1].split("</tr>")[0]
    for cell in (eng(0.012, "m"), eng(0.02, "m"), "60.0 %", eng(1.5e5, "N"), "150.0 %"):
        assert f"<td>{cell}</td>" in r1, cell
    assert "over the force rating" in r1 and "stroke rating" not in r1
    r2 = html.split("f2 (a2)")[1].split("</tr>")[0]
    assert r2.count("not rated") == 2 and "over the" not in r2
    assert actuators_html({"design": {"errors": {}}}) == ""  # a run stored before the figures
