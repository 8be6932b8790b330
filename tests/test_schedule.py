import pytest

from srl.errors import UserError
from srl.utils.schedule import schedule


def test_constant():
    assert schedule("0.2", 0) == 0.2
    assert schedule(0.5, 10**9) == 0.5


def test_linear_interpolates_then_holds():
    spec = "linear(1.0,0.1,100000)"
    assert schedule(spec, 0) == pytest.approx(1.0)
    assert schedule(spec, 50000) == pytest.approx(0.55)
    assert schedule(spec, 100000) == pytest.approx(0.1)
    assert schedule(spec, 10**7) == pytest.approx(0.1)


def test_step_linear_has_two_legs():
    spec = "step_linear(1.0,0.5,100,0.1,200)"
    assert schedule(spec, 50) == pytest.approx(0.75)
    assert schedule(spec, 100) == pytest.approx(0.5)
    assert schedule(spec, 200) == pytest.approx(0.3)
    assert schedule(spec, 10**6) == pytest.approx(0.1)


def test_scientific_notation_and_spaces():
    assert schedule("linear(1, 0.1, 5e5)", 250000) == pytest.approx(0.55)


@pytest.mark.parametrize("spec", ["linear(1.0,0.1)", "cosine(1,0,10)", "", "linear(1,0,0)", "abc"])
def test_bad_strings_are_refused(spec):
    with pytest.raises(UserError):
        schedule(spec, 0)
