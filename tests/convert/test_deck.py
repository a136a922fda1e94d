"""Reading decks: lines, words, variables, and the formulas of equal-style variables (checked
against the precedence rules of the LAMMPS/LIGGGHTS variable documentation)."""
from __future__ import annotations

import math

import pytest

from fragdem.convert.deck import Command, DeckError, Variables, logical_lines, split_words
from fragdem.convert.expressions import ExpressionError, evaluate


@pytest.mark.parametrize("formula, value", [
    ("1 + 2 * 3", 7.0),
    ("(1 + 2) * 3", 9.0),
    ("-2^2", 4.0),               # unary minus binds tighter than ^ (LAMMPS)
    ("2^3^2", 64.0),             # left to right
    ("10 - 4 - 3", 3.0),
    ("7 % 4", 3.0),
    ("2 < 3 && 3 < 2", 0.0),
    ("2 < 3 || 3 < 2", 1.0),
    ("1 |^ 1", 0.0),
    ("!0", 1.0),
    ("sqrt(16) + ln(exp(2)) + log(100)", 8.0),
    ("atan2(1, 1) * 4", math.pi),
    ("PI", math.pi),
    ("round(2.5) + round(-2.5) + floor(1.7) + ceil(1.2)", 3.0),
    ("5.e6 * .5e-1", 2.5e5),
    ("v_a * dt", 6e-5),
])
def test_formulas(formula, value):
    assert evaluate(formula, {"v_a": 6.0, "dt": 1e-5}) == pytest.approx(value, rel=1e-15)


@pytest.mark.parametrize("formula, message", [
    ("1 / 0", "division by zero"),
    ("c_rad * 2", "not a number, a variable"),
    ("gamma(2)", "function gamma"),
    ("(1 + 2", r"expected '\)'"),
    ("1 + ", "expected a value"),
    ("v_missing", "v_missing is not defined"),
    ("2 $ 3", "cannot read"),
])
def test_formulas_that_cannot_be_evaluated(formula, message):
    with pytest.raises(ExpressionError, match=message):
        evaluate(formula, {})


def test_lines_comments_and_continuations(tmp_path):
    deck = tmp_path / "in.test"
    deck.write_text("# title\nfix a all b 1 &\n   2 3&\n  4  # four\n\nprint \"a # b\" # c\n"
                    "run 5\n")
    assert logical_lines(deck) == [("in.test", 2, "fix a all b 1     2 3   4"),
                                   ("in.test", 6, 'print "a # b"'), ("in.test", 7, "run 5")]
    assert split_words('print "a # b" \'c d\' e') == ("print", "a # b", "c d", "e")


def _command(text, line=1):
    return Command("in.test", line, split_words(text), text)


def test_variables_and_their_substitution():
    variables = Variables({"step": 0.0, "dt": 1e-5, "time": 0.0, "elapsed": 0.0})
    assert variables.define(_command("variable r equal 0.002")) is None
    assert variables.define(_command("variable d equal 2*v_r")) is None
    variables.define(_command("variable n index 10 20"))
    variables.define(_command("variable n index 30"))     # an index variable is kept
    variables.define(_command("variable name string belt"))
    variables.define(_command("variable x equal 3"))
    text = variables.substitute("radius ${d} n $n ${name} $(v_d*1000) $x 'quoted $x' "
                                '"${undefined} later"', "here")
    # (quoted text is left for the command to evaluate, as fix print does: LIGGGHTS 3.8
    # substitutes nothing inside single or double quotes, measured)
    assert text == "radius 0.004 n 10 belt 4 3 'quoted $x' \"${undefined} later\""
    variables.define(_command("variable r delete"))
    with pytest.raises(DeckError, match="variable 'r' is not defined"):
        variables.substitute("${d}", "in.test:9")
    note = variables.define(_command("variable g atom 2*radius"))
    assert note[1] == "untranslated"
    with pytest.raises(DeckError, match="of style 'atom' cannot be evaluated"):
        variables.substitute("${g}", "in.test:9")
