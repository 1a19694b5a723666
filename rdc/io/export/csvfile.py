"""CSV: a header row of trace.npz's names, then one row per recorded ISR.

SI columns are written with the shortest text that reads back to the same float64,
registers as their raw integers (exact both); the registers' SI factors are in the MDF4
and Parquet exports and ``docs/registers.md``.  Written a block at a time by pyarrow's
CSV writer.
"""


def write_csv(path, trace, chans, start, stop):
    """Write rows ``[start, stop)`` of the channels ``chans`` of ``trace`` to ``path``.

    Parameters
    ----------
    path : pathlib.Path
        The CSV file.
    trace : rdc.io.export.trace_file.Trace
        The run's trace file.
    chans : list of rdc.io.export.channels.Channel
        The channels written.
    start, stop : int
        The rows written, ``[start, stop)``.
    """
    # pyarrow: heavy to import, needed only here
    import pyarrow as pa
    import pyarrow.csv as pcsv  # (pyarrow, as above)

    names = [c.name for c in chans]
    schema = pa.schema([(c.name, pa.from_numpy_dtype(c.dtype)) for c in chans])
    options = pcsv.WriteOptions(include_header=False, quoting_style="none")
    with open(path, "wb") as f:
        f.write((",".join(names) + "\n").encode())
        with pcsv.CSVWriter(f, schema, write_options=options) as w:
            for t, block in trace.blocks([n for n in names if n != "t"], start, stop):
                block["t"] = t
                w.write_table(pa.table({n: block[n] for n in names}, schema=schema))
