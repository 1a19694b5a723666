"""The one progress reporter of every long command: a tqdm bar, on a terminal only.

``Progress(total, unit, stream)`` draws a tqdm bar on ``stream`` (stderr for the commands)
when both ``stream`` and stdout are terminals, and stays quiet otherwise (output piped to a
file, a test, a worker process without a terminal), so that what a command prints to stdout
and what it writes never depend on it.  Every long loop uses it: the ISRs of a run
(``rdc.sim.driver.run_chunks``), the frequencies of ``bode``/``tune``, the claims of
``paper``, the scenarios of a batch and of a sweep.  Imports nothing of ``rdc``.
"""

import sys


def shown(stream):
    """True if a progress bar on ``stream`` is drawn: it and stdout are terminals.

    Parameters
    ----------
    stream : file or None
        Where the bar would go (None: nowhere).
    """
    if stream is None:
        return False
    try:
        return bool(stream.isatty() and sys.stdout.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed file
        return False


class Progress:
    """A progress bar of ``total`` steps (``update``), or nothing (``shown``).

    Parameters
    ----------
    total : int >= 0
        Steps in all.
    unit : str
        What a step is (``"ISR"``, ``"frequency"``, ``"scenario"``, ...).
    stream : file or None
        Where the bar goes (stderr for the commands; None: no bar).
    initial : int >= 0
        Steps already done (a resumed sweep).
    desc : str or None
        A label before the bar.
    """

    def __init__(self, total, unit, stream=sys.stderr, initial=0, desc=None):
        self.bar = None
        if shown(stream):
            # tqdm on use: most runs draw no bar (its import costs ~30 ms)
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                initial=initial,
                unit=unit,
                desc=desc,
                file=stream,
                dynamic_ncols=True,
                leave=True,
            )

    def update(self, n=1, desc=None):
        """Advance by ``n`` steps; ``desc`` replaces the label (e.g. the step now run).

        Parameters
        ----------
        n : int >= 0
            Steps done since the last update.
        desc : str, optional
            The new label.
        """
        if self.bar is not None:
            if desc is not None:
                self.bar.set_description_str(desc, refresh=n == 0)
            self.bar.update(n)

    def close(self):
        """End the bar (its last state stays on the terminal)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
