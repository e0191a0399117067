"""How the report writes numbers on the page."""

from babblelab.analysis.report.formats import MISSING, fmt, p_text


def test_a_number_that_rounds_to_zero_carries_no_sign() -> None:
    assert fmt(-0.0004, 3) == "0.000" and fmt(-0.0, 2) == "0.00"
    assert fmt(-0.0006, 3) == "-0.001" and fmt(0.125, 2) == "0.12"  # a real negative keeps its sign


def test_missing_values_and_p_values() -> None:
    assert fmt(None) == MISSING and fmt(float("nan")) == MISSING
    assert p_text(0.0004) == "< 0.001" and p_text(0.0123) == "0.012"
