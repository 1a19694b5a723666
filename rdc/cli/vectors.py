"""``rdc-emu vectors``: golden vectors of a closed-loop run (``rdc.io.vectors``) for replay
against a C build of the firmware."""

NO_FIRMWARE_C = (
    "vectors does not run C firmware (no --firmware-c): it records the model's registers as "
    "the reference a C build is replayed against (build/replay); run your ISR in the loop "
    "with run --firmware-c."
)

# Keys vectors sets itself: every ISR is a vector, and every register is recorded.


def add_parser(sub, parents):
    """Add the ``vectors`` command to the ``rdc-emu`` sub-command parsers.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The sub-command parsers (``rdc.cli.parser.build_parser``).
    parents : rdc.cli.options.Parents
        The shared parent parsers (scenario, ``--set``/``--overlay``, ``--out``, ``--firmware-c``).
    """
    p = sub.add_parser(
        "vectors",
        help="golden vectors: a closed-loop run's firmware inputs "
        "and every register after every ISR, for replay against a C build",
        epilog=NO_FIRMWARE_C,
        parents=[parents.scenario, parents.out("out/vectors")],
    )
    p.set_defaults(func=run)


def _refuse_ignored(s):
    from rdc.scenario.ignored import IGNORED_KEYS, refuse_ignored

    refuse_ignored(
        s.scenario, IGNORED_KEYS["vectors"], "vectors", "it records every register of every ISR"
    )


def run(args):
    """``rdc-emu vectors [SCENARIO]``: run the scenario closed loop (fixed point), record the
    firmware's inputs and registers of every ISR, and write the vector set to ``--out``.

    Checked before simulating: ``--out`` (the output rule of ``rdc.io.output``), keys vectors
    would ignore (``run.decimate``, ``run.record``: refused unless default) and the memory
    the run needs (``rdc.io.vectors.peak_bytes`` against ``MEMORY_LIMIT_BYTES``); a
    MemoryError all the same is exit 2 naming the run length (``rdc.cli.run.out_of_memory``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    from firmware_model.registers import STATE_DTYPE
    from rdc.cli import options
    from rdc.cli.run import out_of_memory
    from rdc.errors import ScenarioError
    from rdc.io.vectors import peak_bytes, stream_vectors
    from rdc.sim.driver import MEMORY_LIMIT_BYTES, build, progress_stream

    s = options.setup(args, _refuse_ignored)
    sc, out_dir = s.scenario, args.out
    model = build(sc)
    need = peak_bytes(model)
    if need > MEMORY_LIMIT_BYTES:
        raise ScenarioError(
            "run.duration_s",
            sc["run"]["duration_s"],
            f"a vector set that fits in {MEMORY_LIMIT_BYTES / 2**30:g} GiB while written "
            f"(this one needs {need / 2**30:.3g} GiB for {model.n_isr} ISRs): shorten the run",
        )
    # Streamed into the output set as it runs: memory bounded whatever run.duration_s.
    with out_of_memory(sc, need):
        stream_vectors(out_dir, model, force=args.force, progress=progress_stream(model.n_isr))
    print(
        f"rdc-emu vectors -> {out_dir}/  ({model.n_isr} ISRs, "
        f"{len(STATE_DTYPE.names)} registers each)"
    )
    print(f"  replay against the C twin:  make replay && build/replay {out_dir}")
    return 0
