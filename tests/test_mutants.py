"""The mutation tool keeps up with the code: every mutant of ``tools/mutants.py`` still
applies (its text is found exactly once in its file, the edit still parses, and the tests it
names exist and its ``-k`` selects some of them). Fast: no mutant's tests are run here."""

import ast
import re
import sys

import pytest

from helpers import ROOT

sys.path.insert(0, str(ROOT / "tools"))
from mutants import MUTANTS  # noqa: E402


def test_mutant_names_are_unique_and_each_one_changes_something():
    names = [m.name for m in MUTANTS]
    assert len(names) == len(set(names)), sorted({n for n in names if names.count(n) > 1})
    assert all(m.old != m.new for m in MUTANTS)


@pytest.mark.parametrize("mutant", MUTANTS, ids=lambda m: m.name)
def test_a_mutant_applies_to_the_code_as_it_is(mutant):
    path = ROOT / mutant.file
    assert path.is_file(), f"{mutant.name}: no file {mutant.file}"
    source = path.read_text()
    found = source.count(mutant.old)
    assert found == 1, f"{mutant.name}: its text is found {found} times in {mutant.file} (it has drifted)"
    ast.parse(source.replace(mutant.old, mutant.new), filename=mutant.file)  # a bug, not a syntax error
    files = [ROOT / t.split("::")[0] for t in mutant.tests]
    missing = [str(f.relative_to(ROOT)) for f in files if not f.is_file()]
    assert not missing, f"{mutant.name}: no test file {', '.join(missing)}"
    tests = [name for f in files for name in re.findall(r"^(?:async )?def (test_\w+)", f.read_text(), re.M)]
    assert tests, f"{mutant.name}: its test files hold no test"
    if mutant.k:  # (pytest -k matches any part of a test's name, case-insensitively)
        words = [w for w in re.split(r"\bor\b|\band\b|[()\s]", re.sub(r"\bnot\s+\w+", "", mutant.k)) if w]
        assert not words or any(w.lower() in t.lower() for w in words for t in tests), \
            f"{mutant.name}: -k {mutant.k!r} selects none of its tests"
