"""rdc-emu export (MDF4, VCD, CSV, Parquet), run --export, and MDF4 captures in.

Every written file is read back by an independent reader (asammdf for MDF4, vcdvcd for
VCD, pyarrow for CSV and Parquet) and must give every value of trace.npz: registers
exactly, SI columns exactly, a register's physical value within the float rounding of
its conversion.
"""

import json
import os

import numpy as np
import pytest

asammdf = pytest.importorskip("asammdf")
vcdvcd = pytest.importorskip("vcdvcd")
pytest.importorskip("vcd")

from firmware_model.registers import STATE_FIELDS  # noqa: E402
from rdc.analysis.capture_io import example_capture, write_capture  # noqa: E402
from rdc.cli import export as cli_export  # noqa: E402
from rdc.cli import main  # noqa: E402
from rdc.io.export import FORMATS  # noqa: E402
from rdc.io.export.channels import register_factor, scenario_context  # noqa: E402
from rdc.scenario import load  # noqa: E402

SHORT = ["--set", "run.duration_s=0.02"]
MODES = {
    "observer": [],
    "traditional": ["--set", "firmware.rdc=traditional"],
    "float": ["--reference", "float"],
    "modes": [
        "--set",
        "firmware.angle=cmsis_q31",
        "--set",
        "firmware.decoupling=true",
        "--set",
        "firmware.velocity_divider=4",
        "--set",
        "run.decimate=3",
        "--set",
        "resolver.pole_pairs=3",
    ],
    "correlate": [
        "--set",
        "adc.samples_per_isr=4",
        "--set",
        "resolver.excitation_hz=8000",
        "--set",
        "firmware.angle=cmsis_q15",
    ],
}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A run directory per mode, a capture's and a batch member's."""
    root = tmp_path_factory.mktemp("export")
    out = {}
    for name, args in MODES.items():
        d = str(root / name)
        assert main(["run", *SHORT, *args, "--out", d]) == 0
        out[name] = d
    cap = str(root / "cap.npz")
    write_capture(cap, example_capture(n_isr=320))
    out["capture"] = str(root / "capture")
    assert main(["capture", cap, "--out", out["capture"]]) == 0
    sc = root / "member.toml"
    sc.write_text("[run]\nduration_s = 0.01\n")
    sc2 = root / "other.toml"
    sc2.write_text('[firmware]\nrdc = "traditional"\n[run]\nduration_s = 0.01\n')
    assert main(["run", str(sc), str(sc2), "--out", str(root / "batch")]) == 0
    out["batch_member"] = str(root / "batch" / "other")
    return out


def _npz(d):
    with np.load(os.path.join(d, "trace.npz")) as z:
        return {k: z[k] for k in z.files}


def _factors(d):
    with open(os.path.join(d, "summary.json")) as f:
        sc = json.load(f)["scenario"]
    ctx = scenario_context(sc)
    return {"reg_" + f[0]: register_factor(f[2], f[3], ctx)[0] for f in STATE_FIELDS}


KINDS = [*MODES, "capture", "batch_member"]


@pytest.mark.parametrize("kind", KINDS)
def test_mf4_reads_back_exactly(runs, kind, tmp_path):
    d = runs[kind]
    out = str(tmp_path / "t.mf4")
    assert main(["export", d, "--format", "mf4", "--out", out]) == 0
    tr = _npz(d)
    factors = _factors(d)
    with asammdf.MDF(out) as mdf:
        assert {mdf.groups[i].channel_group.acq_name for i in range(len(mdf.groups))} == {
            "plant",
            "estimates",
            "registers",
        }
        for name, col in tr.items():
            if name == "t":
                continue
            raw = mdf.get(name, raw=True)
            assert raw.samples.dtype == col.dtype, name
            assert np.array_equal(raw.samples, col), name
            assert np.array_equal(raw.timestamps, tr["t"]), name
            if name.startswith("reg_") and factors[name] is not None:
                phys = mdf.get(name).samples
                want = col.astype(float) * factors[name]
                np.testing.assert_allclose(phys, want, rtol=4e-16, atol=0, err_msg=name)
        assert mdf.get("v_est").unit == "rad/s"
        assert mdf.get("reg_i_cmd").unit == "A"
        header = mdf.header.comment
        text = mdf.header.description
    with open(os.path.join(d, "summary.json")) as f:
        sc = json.load(f)["scenario"]
    assert "rdc-emu" in header and "tool_version" in header
    assert json.loads(text.split("scenario (resolved):\n", 1)[1]) == sc


def _vcd_values(sig, stamps):
    """The value of a vcdvcd signal at each of ``stamps`` (from its changes)."""
    times = np.array([t for t, _ in sig.tv])
    idx = np.searchsorted(times, stamps, side="right") - 1
    vals = [v for _, v in sig.tv]
    return [vals[i] for i in idx]


def _twos(bits, width):
    v = int(bits, 2)
    return v - (1 << width) if v >> (width - 1) else v


@pytest.mark.parametrize("kind", KINDS)
def test_vcd_reads_back_exactly(runs, kind, tmp_path):
    d = runs[kind]
    out = str(tmp_path / "t.vcd")
    assert main(["export", d, "--format", "vcd", "--out", out]) == 0
    assert os.path.isfile(str(tmp_path / "t.gtkw"))
    gtkw = (tmp_path / "t.gtkw").read_text()
    assert '[dumpfile] "t.vcd"' in gtkw and "estimates.v_est" in gtkw
    tr = _npz(d)
    v = vcdvcd.VCDVCD(out, store_tvs=True)
    assert v.timescale["unit"] == "ns" and v.timescale["magnitude"] == 1
    stamps = np.rint(tr["t"] * 1e9).astype(np.int64)
    assert np.array_equal(stamps * 1e-9, tr["t"]) or np.all(np.abs(stamps * 1e-9 - tr["t"]) < 1e-15)
    for name, col in tr.items():
        if name == "t":
            continue
        scope = "registers" if name.startswith("reg_") else None
        ref = next(r for r in v.references_to_ids if r.split(".")[-1] == name)
        assert scope is None or ref.startswith(scope)
        got = _vcd_values(v[ref], stamps)
        if col.dtype.kind in "iu":
            width = 8 * col.dtype.itemsize
            assert v[ref].size == str(width) or int(v[ref].size) == width
            vals = np.array([_twos(b, width) for b in got], dtype=col.dtype)
        else:
            vals = np.array([float(s) for s in got])
        assert np.array_equal(vals, col, equal_nan=col.dtype.kind == "f"), name


@pytest.mark.parametrize("kind", ["observer", "capture"])
def test_csv_and_parquet_read_back_exactly(runs, kind, tmp_path):
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    d = runs[kind]
    tr = _npz(d)
    assert main(["export", d, "--format", "csv", "--out", str(tmp_path / "t.csv")]) == 0
    assert main(["export", d, "--format", "parquet", "--out", str(tmp_path / "t.parquet")]) == 0
    header = (tmp_path / "t.csv").read_text().split("\n", 1)[0]
    assert header.split(",") == list(tr)
    for table in (pcsv.read_csv(str(tmp_path / "t.csv")), pq.read_table(tmp_path / "t.parquet")):
        assert table.column_names == list(tr)
        for name, col in tr.items():
            got = table.column(name).to_numpy()
            assert np.array_equal(got.astype(col.dtype), col, equal_nan=True), name
    meta = pq.read_schema(tmp_path / "t.parquet")
    assert meta.field("reg_prd").metadata[b"unit"] == b"rad"
    assert b"scenario" in meta.metadata


def test_columns_and_time_range(runs, tmp_path):
    d = runs["observer"]
    tr = _npz(d)
    out = str(tmp_path / "part.csv")
    args = ["export", d, "--format", "csv", "--out", out, "--columns", "v_est,reg_prd"]
    assert main([*args, "--from", "0.005", "--to", "0.01"]) == 0
    import pyarrow.csv as pcsv

    table = pcsv.read_csv(out)
    keep = (tr["t"] >= 0.005) & (tr["t"] <= 0.01)
    assert table.column_names == ["t", "v_est", "reg_prd"]
    assert np.array_equal(table.column("t").to_numpy(), tr["t"][keep])
    assert np.array_equal(table.column("reg_prd").to_numpy(), tr["reg_prd"][keep])
    out2 = str(tmp_path / "regs.vcd")
    assert main(["export", d, "--format", "vcd", "--out", out2, "--columns", "registers"]) == 0
    refs = vcdvcd.VCDVCD(out2, store_tvs=False).references_to_ids
    assert all(r.startswith("registers.") for r in refs)


def test_refusals_exit_2_naming_the_value(runs, tmp_path, capsys):
    d = runs["observer"]
    out = tmp_path / "x.mf4"
    out.write_text("mine")
    assert main(["export", d, "--format", "mf4", "--out", str(out)]) == 2
    assert str(out) in capsys.readouterr().err and out.read_text() == "mine"
    assert main(["export", d, "--format", "mf4", "--out", str(out), "--force"]) == 0
    assert out.read_bytes()[:3] == b"MDF"
    assert (
        main(
            ["export", d, "--format", "csv", "--out", str(tmp_path / "a.csv"), "--columns", "nope"]
        )
        == 2
    )
    assert "nope" in capsys.readouterr().err
    assert (
        main(["export", d, "--format", "csv", "--out", str(tmp_path / "b.csv"), "--from", "5"]) == 2
    )
    assert "--from = 5" in capsys.readouterr().err
    assert main(["export", str(tmp_path), "--format", "csv"]) == 2
    assert "trace.npz" in capsys.readouterr().err
    assert not os.path.exists(tmp_path / "a.csv") and not os.path.exists(tmp_path / "b.csv")
    assert [p for p in os.listdir(tmp_path) if p.startswith(".rdc-tmp")] == []


def test_run_export_writes_beside_the_trace(tmp_path):
    d = str(tmp_path / "r")
    assert main(["run", *SHORT, "--out", d, "--export", "mf4", "--export", "vcd"]) == 0
    assert {"trace.npz", "trace.mf4", "trace.vcd", "trace.gtkw"} <= set(os.listdir(d))
    with asammdf.MDF(os.path.join(d, "trace.mf4")) as mdf:
        assert np.array_equal(mdf.get("reg_prd", raw=True).samples, _npz(d)["reg_prd"])
    assert main(["run", *SHORT, "--set", "run.record=false", "--out", d, "--export", "csv"]) == 2


def test_formats_in_step():
    assert tuple(FORMATS) == cli_export.FORMATS


def test_every_register_has_a_conversion():
    ctx = scenario_context(load(None, []))
    for name, _, fmt, unit, _, _ in STATE_FIELDS:
        factor, si = register_factor(fmt, unit, ctx)
        assert factor is None or factor > 0, name
    assert register_factor("angle", "elec", ctx)[0] == 2 * np.pi / 2**32
    assert register_factor("Q15", "cur", ctx)[1] == "A"


@pytest.mark.parametrize("mapping", [None, "sin=S1,cos=C1,excitation=EXC,angle=ENC"])
def test_mdf4_capture_gives_the_same_registers(tmp_path, mapping):
    cap = example_capture(n_isr=320)
    npz = str(tmp_path / "c.npz")
    write_capture(npz, cap)
    mf4 = str(tmp_path / "c.mf4")
    if mapping is None:
        write_capture(mf4, cap)
        extra = []
    else:
        rename = dict(item.split("=") for item in mapping.split(","))
        from rdc.io.mdf_capture import write_mdf_capture

        write_mdf_capture(mf4, {rename.get(k, k): v for k, v in cap.items()})
        extra = ["--map", mapping]
    assert main(["capture", npz, "--out", str(tmp_path / "a")]) == 0
    assert main(["capture", mf4, *extra, "--out", str(tmp_path / "b")]) == 0
    a, b = _npz(str(tmp_path / "a")), _npz(str(tmp_path / "b"))
    assert list(a) == list(b)
    for k in a:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k], equal_nan=True), k


def test_mdf4_capture_checks(tmp_path, capsys):
    cap = example_capture(n_isr=320)
    mf4 = str(tmp_path / "c.mf4")
    write_capture(mf4, {k: v for k, v in cap.items() if k != "cos"})
    assert main(["capture", mf4, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "no column 'cos'" in err and "sin" in err
    bad = tmp_path / "bad.mf4"
    bad.write_bytes(b"not an mdf file at all")
    assert main(["capture", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "cannot be read" in capsys.readouterr().err


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_blocks_join_seamlessly(runs, fmt, tmp_path, monkeypatch):
    """Small blocks (a block boundary every 7 rows) give the same file content."""
    from rdc.io.export import export_run, trace_file

    d = runs["modes"]
    whole = str(tmp_path / f"whole{FORMATS[fmt]}")
    export_run(d, fmt, whole, t_from=0.002, t_to=0.008)
    monkeypatch.setattr(trace_file, "BLOCK_ROWS", 7)
    small = str(tmp_path / f"small{FORMATS[fmt]}")
    export_run(d, fmt, small, t_from=0.002, t_to=0.008)
    if fmt == "mf4":
        with asammdf.MDF(whole) as a, asammdf.MDF(small) as b:
            for name in _npz(d):
                if name != "t":
                    x, y = a.get(name, raw=True), b.get(name, raw=True)
                    assert np.array_equal(x.samples, y.samples), name
                    assert np.array_equal(x.timestamps, y.timestamps), name
    elif fmt == "parquet":
        import pyarrow.parquet as pq

        assert pq.read_table(whole).equals(pq.read_table(small))
    else:
        with open(whole, "rb") as f, open(small, "rb") as g:
            assert f.read() == g.read()


def _fake_run(d, t, **cols):
    os.makedirs(d)
    np.savez(os.path.join(d, "trace.npz"), t=t, **cols)
    with open(os.path.join(d, "summary.json"), "w") as f:
        json.dump({"scenario": load(None, [])}, f)
    return d


def test_vcd_timescale_of_instants_that_are_not_whole_ns(tmp_path):
    from rdc.io.export import export_run

    t = -1e-6 + np.arange(50) / 15000.0  # 66666.66... ns steps, starting before 0
    d = _fake_run(str(tmp_path / "r"), t, v_est=np.sin(t), reg_prd=np.arange(50, dtype=np.int32))
    out = str(tmp_path / "t.vcd")
    info = export_run(d, "vcd", out)
    assert info["timescale"] == "1 fs"
    text = open(out).read()
    assert "rounded to 1 fs" in text and "time 0 is t = -1e-06 s" in text
    v = vcdvcd.VCDVCD(out, store_tvs=True)
    times = np.array([tt for tt, _ in v["registers.reg_prd"].tv[1:]])
    assert np.array_equal(times, np.rint((t + 1e-6) * 1e15).astype(np.int64))
    d2 = _fake_run(str(tmp_path / "r2"), np.arange(50) * 62.5e-6 + 31.25e-6, v_est=np.ones(50))
    assert export_run(d2, "vcd", str(tmp_path / "u.vcd"))["timescale"] == "1 ns"
    assert main(["export", d2, "--format", "csv", "--columns", "t"]) == 2
