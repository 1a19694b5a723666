"""The register map: docs/registers.md is generated, every field is fully documented, and the
numpy dtypes have the documented widths (C struct layout) and hold the documented ranges."""

import pathlib
import re

import numpy as np
import pytest

from firmware_model import registers as R

DOC = pathlib.Path(__file__).resolve().parent.parent / "docs" / "registers.md"
ALL_FIELDS = [("state", f) for f in R.STATE_FIELDS] + [("param", f) for f in R.PARAM_FIELDS]
C_TYPES = {"int16_t": np.int16, "int32_t": np.int32, "int64_t": np.int64}
FORMATS = {"Q0", "Q15", "Q16", "Q31", "Q31*K", "angle", "bits", "bool", "enum", "mant", "shift"}
# Symbols used in documented ranges, replaced by their largest legal value.
SYMBOLS = {"M": R.MAX_PHASES, "pp": 32, "i_lim": 32767}


def parse_range(text, storage):
    """Documented range text -> (lo, hi) integers (the storage type's limits for 'int32' etc.)."""
    text = text.strip()
    info = np.iinfo(storage)
    if text.endswith("(wraps)"):
        text = text[: -len("(wraps)")].strip()
    named = {"int16": np.int16, "int32": np.int32, "int64": np.int64}
    if text in named:
        return int(np.iinfo(named[text]).min), int(np.iinfo(named[text]).max)
    if text == ">= 0":
        return 0, int(info.max)

    def value(expr):
        expr = expr.strip()
        for sym, v in SYMBOLS.items():
            expr = re.sub(rf"\b{sym}\b", str(v), expr)
        if not re.fullmatch(r"[0-9^<+\- ]+", expr):
            raise ValueError(f"unparsed range expression {expr!r}")
        return int(eval(expr.replace("^", "**")))  # noqa: S307 -- digits and operators only

    if text.startswith("+-"):
        v = value(text[2:])
        return -v, v
    lo, hi = text.split("..")
    return value(lo), value(hi)


def test_docs_match_generated_map():
    assert DOC.read_text() == R.register_map_markdown()


@pytest.mark.parametrize("kind,field", ALL_FIELDS, ids=lambda x: x if isinstance(x, str) else x[0])
def test_every_field_is_documented(kind, field):
    assert len(field) == 6
    name, storage, fmt, unit, rng, meaning = field
    assert re.fullmatch(r"[a-z][a-z0-9_]*", name)
    assert storage in (np.int16, np.int32, np.int64), (name, storage)
    assert fmt in FORMATS, (name, fmt)
    for what, text in (("unit", unit), ("range", rng), ("meaning", meaning)):
        assert isinstance(text, str) and text.strip(), (name, what)
    assert len(meaning) >= 4, (name, meaning)
    # The documented range must fit the storage width (a register that can hold its range).
    lo, hi = parse_range(rng, storage)
    info = np.iinfo(storage)
    assert info.min <= lo <= hi <= info.max, (name, rng, storage)
    # The markdown row states the C type of the same width.
    row = next(line for line in R.register_map_markdown().splitlines() if f"| `{name}` |" in line)
    c_type = row.split("|")[2].strip().strip("`")
    assert np.dtype(C_TYPES[c_type]).itemsize == np.dtype(storage).itemsize, (name, c_type)


def test_names_unique_and_rows_present():
    md = R.register_map_markdown()
    for fields in (R.STATE_FIELDS, R.PARAM_FIELDS):
        names = [f[0] for f in fields]
        assert len(names) == len(set(names))
        for n in names:
            assert md.count(f"| `{n}` |") == 1, n
    assert R.STATE_NAMES == tuple(f[0] for f in R.STATE_FIELDS)
    for bit, name in R.FAULT_NAMES.items():
        assert f"| {bit} | {name} |" in md


@pytest.mark.parametrize(
    "dtype,fields", [(R.STATE_DTYPE, R.STATE_FIELDS), (R.PARAM_DTYPE, R.PARAM_FIELDS)]
)
def test_dtypes_have_documented_widths_and_c_layout(dtype, fields):
    assert dtype.names == tuple(f[0] for f in fields)
    assert dtype.isalignedstruct
    end = 0
    for name, storage, *_ in fields:
        ftype, offset = dtype.fields[name][:2]
        width = np.dtype(storage).itemsize
        assert ftype == np.dtype(storage), name
        assert ftype.itemsize == width, name
        # C layout: each member at the next offset aligned to its own size.
        expected = -(-end // width) * width
        assert offset == expected, (name, offset, expected)
        end = offset + width
    align = max(np.dtype(f[1]).itemsize for f in fields)
    assert dtype.itemsize == -(-end // align) * align


def test_new_records_are_zero():
    s = R.new_state()
    p = R.new_params()
    assert s.dtype == R.STATE_DTYPE and p.dtype == R.PARAM_DTYPE
    assert all(int(s[n]) == 0 for n in R.STATE_DTYPE.names)
    assert all(int(p[n]) == 0 for n in R.PARAM_DTYPE.names)


def test_range_parser_rejects_garbage():
    # The parser itself must be able to fail, so an undocumented range cannot slip through.
    with pytest.raises(ValueError):
        parse_range("0..lots", np.int32)
    assert parse_range("+-2^46", np.int64) == (-(2**46), 2**46)
    assert parse_range("0..M-1", np.int32) == (0, R.MAX_PHASES - 1)
    assert parse_range("int32 (wraps)", np.int32) == (-(2**31), 2**31 - 1)
