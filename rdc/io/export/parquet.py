"""Parquet: one column per trace.npz column in its own type (float64 SI, int32/int64 raw
registers), one row group per block.  Each field's metadata holds its ``group``,
``unit``, ``factor`` (register raw -> SI) and ``comment``; the file's metadata the tool,
its version and the resolved scenario (JSON)."""


def write_parquet(path, trace, chans, start, stop, properties):
    """Write rows ``[start, stop)`` of the channels ``chans`` of ``trace`` to ``path``.

    Parameters
    ----------
    path : pathlib.Path
        The Parquet file.
    trace : rdc.io.export.trace_file.Trace
        The run's trace file.
    chans : list of rdc.io.export.channels.Channel
        The channels written.
    start, stop : int
        The rows written, ``[start, stop)``.
    properties : dict of str
        The file's key-value metadata.
    """
    # pyarrow: heavy to import, needed only here
    import pyarrow as pa
    import pyarrow.parquet as pq  # (pyarrow, as above)

    fields = []
    for c in chans:
        meta = {"group": c.group, "unit": c.unit, "comment": c.comment}
        if c.factor is not None:
            meta["factor"] = repr(c.factor)
        fields.append(pa.field(c.name, pa.from_numpy_dtype(c.dtype), metadata=meta))
    schema = pa.schema(fields, metadata={k: str(v) for k, v in properties.items()})
    names = [c.name for c in chans]
    with pq.ParquetWriter(path, schema) as w:
        for t, block in trace.blocks([n for n in names if n != "t"], start, stop):
            block["t"] = t
            w.write_table(pa.table({n: block[n] for n in names}, schema=schema))
