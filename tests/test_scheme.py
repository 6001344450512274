"""The scheme type: letters convert, properties follow Section 4, bad letters are named."""

import pytest

from auvdmpc.scheme import Scheme


def test_letters_convert_and_compare_as_strings() -> None:
    assert Scheme("a") is Scheme.A
    assert Scheme.B == "b"
    assert [s.value for s in Scheme] == ["a", "b", "c"]


@pytest.mark.parametrize(
    ("scheme", "dual_loop", "uses_observer", "laguerre"),
    [(Scheme.A, True, True, True), (Scheme.B, True, True, False), (Scheme.C, False, False, False)],
)
def test_properties_follow_section_4(
    scheme: Scheme, dual_loop: bool, uses_observer: bool, laguerre: bool
) -> None:
    assert (scheme.dual_loop, scheme.uses_observer, scheme.laguerre) == (
        dual_loop,
        uses_observer,
        laguerre,
    )


def test_parse_names_the_bad_value() -> None:
    assert Scheme.parse("c") is Scheme.C
    with pytest.raises(ValueError, match=r"scheme: 'd' is not a scheme; expected one of 'a'"):
        Scheme.parse("d")
