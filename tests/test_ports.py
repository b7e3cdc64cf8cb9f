"""Port tables: names, sizes, value references, and refusals of bad declarations."""
import pytest

from models.framework.ports import Input, Output, Param, UnitSpec


def _spec(ports):
    return UnitSpec(name="t", description="", ports=tuple(ports), core=object)


def test_vectors_become_structured_names_with_consecutive_value_references():
    spec = _spec([Input("u", 3, "m"), Output("y", 1, "m"), Param("k", 2, ("N", "s"), default=[1, 2])])
    names = [(s.vr, s.name, s.unit) for s in spec.scalars()]
    assert names == [(0, "u[1]", "m"), (1, "u[2]", "m"), (2, "u[3]", "m"), (3, "y", "m"),
                     (4, "k[1]", "N"), (5, "k[2]", "s")]
    assert [s.default for s in spec.scalars()][-2:] == [1, 2]


@pytest.mark.parametrize("make, match", [
    (lambda: Input("1x"), "identifier"),
    (lambda: Input("u", 2, ("m",)), "entries"),
    (lambda: Param("k", 2, "m", default=[1, 2, 3]), "entries"),
    (lambda: Input("u", 0), "size"),
    (lambda: Output("y", type="Float"), "type"),
])
def test_bad_port_declarations_are_refused(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_unit_refuses_duplicates_and_unknown_dependencies():
    with pytest.raises(ValueError, match="duplicate"):
        _spec([Input("u"), Output("u")])
    with pytest.raises(ValueError, match="unknown inputs"):
        _spec([Input("u"), Output("y", depends_on=("w",))])
