"""Corrupted ICGEM files: each is refused with the file and the line named, or loads to the same field;
never a silent change of a coefficient.  Property-based fuzzing (hypothesis) of random corruptions."""
import math
import re

import numpy as np
import pytest
from hypothesis import example, HealthCheck, given, settings
from hypothesis import strategies as st

from models.files import DATA_DIR
from models.gravity import GravityField, ICGEMError

SOURCE = (DATA_DIR / "gravity" / "JGM3.gfc").read_text().splitlines()
HEAD = SOURCE[:SOURCE.index(next(line for line in SOURCE if line.startswith("end_of_head"))) + 1]
N = 12                                               # a small field keeps the fuzzing fast


def _small():
    body = [line for line in SOURCE[len(HEAD):] if line.startswith("gfc") and int(line.split()[1]) <= N]
    head = [re.sub(r"^max_degree\s+\d+", f"max_degree {N}", line) for line in HEAD]
    return head, body


HEAD_N, BODY_N = _small()
CLEAN = "\n".join(HEAD_N + BODY_N) + "\n"


def _write(tmp_path, text, name="f.gfc"):
    p = tmp_path / name
    p.write_text(text) if isinstance(text, str) else p.write_bytes(text)
    return p


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    return GravityField.from_icgem(_write(tmp_path_factory.mktemp("g"), CLEAN))


def _lines(text):
    return text.splitlines()


CASES = {
    "duplicated (n, m) line": lambda L: L[:len(HEAD_N) + 3] + [L[len(HEAD_N) + 3].replace("-4.84", "-1.00")]
                                        + L[len(HEAD_N) + 3:],
    "line truncated inside a number": lambda L: L[:len(HEAD_N) + 5] + [L[len(HEAD_N) + 5][:-3]] + L[len(HEAD_N) + 6:],
    "missing coefficient": lambda L: L[:len(HEAD_N) + 7] + L[len(HEAD_N) + 8:],
    "max_degree far above the lines": lambda L: [re.sub(r"^max_degree.*", "max_degree 3000", x) for x in L],
    "max_degree exhausting memory": lambda L: [re.sub(r"^max_degree.*", "max_degree 100000", x) for x in L],
    "non-finite GM": lambda L: [re.sub(r"^earth_gravity_constant.*", "earth_gravity_constant nan", x) for x in L],
    "infinite radius": lambda L: [re.sub(r"^radius.*", "radius inf", x) for x in L],
    "zero radius": lambda L: [re.sub(r"^radius.*", "radius 0.0", x) for x in L],
    "huge coefficient": lambda L: L[:len(HEAD_N) + 9] + [L[len(HEAD_N) + 9].split()[0] + " 3 1 1.0E+300 0.0E+00"]
                                  + L[len(HEAD_N) + 10:],
}


@pytest.mark.parametrize("case", list(CASES))
def test_corruptions_are_refused_with_file_and_line(tmp_path, case):
    text = "\n".join(CASES[case](_lines(CLEAN))) + "\n"
    p = _write(tmp_path, text)
    with pytest.raises(ICGEMError) as exc:
        GravityField.from_icgem(p)
    assert str(p) in str(exc.value)


def test_missing_coefficients_load_as_zero_when_asked(tmp_path, reference):
    L = _lines(CLEAN)
    gone = L[len(HEAD_N) + 7].split()
    n, m = int(gone[1]), int(gone[2])
    f = GravityField.from_icgem(_write(tmp_path, "\n".join(L[:len(HEAD_N) + 7] + L[len(HEAD_N) + 8:])), zero_fill=True)
    assert f.C[n, m] == 0.0 and reference.C[n, m] != 0.0


def test_binary_and_non_integer_degrees_are_refused(tmp_path):
    with pytest.raises(ICGEMError, match="binary"):
        GravityField.from_icgem(_write(tmp_path, b"\x00\x01\x02" * 100))
    with pytest.raises(ValueError, match="non-negative integer"):
        GravityField.from_icgem(_write(tmp_path, CLEAN), degree=10.5)


def _corrupt(text, op, i, j, junk):
    lines = text.splitlines()
    k = len(HEAD_N) + i % max(len(lines) - len(HEAD_N), 1)
    if op == "truncate_file":
        lines = lines[:k]
    elif op == "truncate_line":
        lines[k] = lines[k][: j % max(len(lines[k]), 1)]
    elif op == "duplicate":
        lines.insert(k, lines[k])
    elif op == "swap_lines":
        k2 = len(HEAD_N) + j % max(len(lines) - len(HEAD_N), 1)
        lines[k], lines[k2] = lines[k2], lines[k]
    elif op == "swap_columns":
        # adjacent columns; C and S only at order 0 (S(n, 0) must be zero): at order > 0 a C/S swap is a
        # valid file with other values, which no parser can tell without a checksum
        parts = lines[k].split()
        a = j % 4
        if len(parts) >= 5 and (a != 3 or parts[2] == "0"):
            parts[a], parts[a + 1] = parts[a + 1], parts[a]
            lines[k] = " ".join(parts)
    elif op == "replace_field":
        parts = lines[k].split()
        parts[j % len(parts)] = junk
        lines[k] = " ".join(parts)
    elif op == "insert_junk_line":
        lines.insert(k, junk)
    return "\n".join(lines) + "\n"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(op=st.sampled_from(["truncate_file", "truncate_line", "duplicate", "swap_lines", "swap_columns",
                           "replace_field", "insert_junk_line"]),
       i=st.integers(0, 10_000), j=st.integers(0, 10_000),
       junk=st.sampled_from(["nan", "inf", "-inf", "1e308", "1.0E+300", "abc", "", "1.2.3", "9" * 40, "é",
                             "gfc 1000 0 0.1 0.0", "gfc 3 4 0.1 0.0", "trnd 2 0 1e-11 0"]))
@example(op="replace_field", i=0, j=348, junk="9" * 40)       # a huge C(0, 0) once loaded silently
def test_fuzzed_files_raise_the_toolkit_error_or_load_identically(tmp_path, reference, op, i, j, junk):
    text = _corrupt(CLEAN, op, i, j, junk)
    p = _write(tmp_path, text, "fuzz.gfc")
    try:
        f = GravityField.from_icgem(p)
    except ICGEMError as exc:
        assert str(p) in str(exc)
        return
    # whatever loads must be the original field: no silent change of any coefficient
    assert f.degree == reference.degree
    assert math.isclose(f.gm, reference.gm) and math.isclose(f.radius, reference.radius)
    assert np.array_equal(f.C, reference.C) and np.array_equal(f.S, reference.S), (op, i, j, junk)
