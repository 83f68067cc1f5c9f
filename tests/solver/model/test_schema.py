"""The settings engine: a field's definition, and the generic checks made from it."""

from dataclasses import dataclass, fields

import pytest

from workbench.solver.model.schema import (
    DesignError,
    check_fields,
    check_value,
    field_default,
    field_key,
    setting,
)


@dataclass(frozen=True)
class _Example:
    count: int = setting(3, bounds="[1, inf)", limit=50, help="a count")
    share: float = setting(0.5, unit="-", bounds="(0, 1]", help="a share")
    kind: str = setting("a", choices=("a", "b"), help="a choice")
    gap: float | None = setting(None, type="number", bounds="(0, inf)", help="optional")
    values: tuple[float, ...] = setting((), type="numbers", bounds="[0, 10]", index_from=1)
    deep: int = setting(2, key="sub.deep", magnitude=(1.0, 9.0), help="in a sub-table")

    def __post_init__(self):
        check_fields(self, "example")


def _md(name):
    return next(f for f in fields(_Example) if f.name == name).metadata


def test_the_type_is_found_from_the_default_and_the_definition_is_kept_whole():
    assert [_md(n)["type"] for n in ("count", "share", "kind", "gap", "values")] == [
        "integer",
        "number",
        "choice",
        "number",
        "numbers",
    ]
    assert _md("share")["interval"] == (0.0, 1.0, True, False)
    assert _md("gap")["optional"] and not _md("share")["optional"]
    assert _md("count")["limit"] == 50 and _md("deep")["magnitude"] == (1.0, 9.0)
    deep = next(f for f in fields(_Example) if f.name == "deep")
    assert field_key(deep) == "sub.deep" and field_default(deep) == 2
    with pytest.raises(TypeError, match="give its type"):
        setting(object())


@pytest.mark.parametrize(
    ("changes", "field", "reason"),
    [
        ({"count": 0}, "example.count", "must be at least 1, got 0"),
        ({"count": 2.0}, "example.count", "expected an integer"),
        ({"share": 0.0}, "example.share", "must be positive (range (0, 1]), got 0"),
        ({"share": 1.5}, "example.share", "must be at most 1 (range (0, 1]), got 1.5"),
        ({"share": float("nan")}, "example.share", "must be finite"),
        ({"kind": "c"}, "example.kind", "must be one of 'a', 'b', got 'c'"),
        ({"values": (1.0, 11.0)}, "example.values[2]", "must be at most 10"),
        ({"values": "12"}, "example.values", "expected a list of numbers"),
        ({"deep": True}, "example.sub.deep", "expected an integer"),
    ],
)
def test_a_bad_value_is_refused_naming_its_field_and_the_reason(changes, field, reason):
    with pytest.raises(DesignError) as info:
        _Example(**changes)
    assert info.value.field == field
    assert reason in info.value.reason


def test_an_accepted_list_is_stored_as_a_tuple_and_none_passes_when_optional():
    e = _Example(values=[1.0, 2.0], gap=None)
    assert e.values == (1.0, 2.0) and e.gap is None
    assert check_value("x", [0.0], _md("values")) == (0.0,)
