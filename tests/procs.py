"""Processes seen through /proc (Linux), for the tests that check nothing is left behind."""

import os


def alive(pid):
    """Whether process ``pid`` exists and is not a zombie.

    Parameters
    ----------
    pid : int
        The process.
    """
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(") ", 1)[1][0] != "Z"
    except FileNotFoundError:
        return False


def marked(mark):
    """The live processes whose environment holds ``RDC_TEST_MARK=mark``.

    Parameters
    ----------
    mark : str
        The marker's value.
    """
    pids = []
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/environ", "rb") as f:
                env = f.read().split(b"\0")
        except OSError:  # gone, or not ours
            continue
        if f"RDC_TEST_MARK={mark}".encode() in env and alive(int(name)):
            pids.append(int(name))
    return pids
