"""What the stability studies (benchmarks/stability_*.py, docs/stability.md) and
benchmarks/speed_vs_accuracy.py share: the markdown tables they print, the CPU-timed call
that turns a refusal into a result, the log-log slope of their power laws, and the
matplotlib boilerplate of their charts.

Import it from a script of this folder (the folder is on ``sys.path`` when a script in it
runs; tests put it there themselves).  Times are ``time.process_time`` (CPU seconds of this
process: the machines' cores are shared).
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

from jamcert import certify
from jamcert.errors import JamcertError

#: where the committed charts go (docs/img of the repository)
IMG = Path(__file__).resolve().parent.parent / "docs" / "img"


def markdown_table(rows, cols, fmt=None):
    """Rows (dicts) as a markdown table over ``cols``; ``fmt`` maps a column to a format."""
    fmt = fmt or {}

    def cell(v, c):
        if v is None:
            return "—"
        if isinstance(v, float):
            return format(v, fmt.get(c, ".3g"))
        return str(v)

    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    out += ["| " + " | ".join(cell(r.get(c), c) for c in cols) + " |" for r in rows]
    return "\n".join(out)


def loglog_slope(x, y):
    """Least-squares slope of log|y| against log x (the power of a power law)."""
    x, y = np.asarray(x, float), np.abs(np.asarray(y, float))
    return float(np.polyfit(np.log(x), np.log(y), 1)[0])


def timed(fn, *a, catch=JamcertError, **kw):
    """(result or None, CPU seconds, the caught exception or None), warnings silenced.

    A refusal (an exception of type ``catch``) is a measurement too; anything else raises.
    """
    t = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            out = fn(*a, **kw)
        except catch as exc:
            return None, time.process_time() - t, exc
    return out, time.process_time() - t, None


def timed_certify(p, **kw):
    """`timed` certify: (certificate or None, CPU s, repr of the refusal or None)."""
    c, t, exc = timed(certify, p, **kw)
    return c, t, None if exc is None else repr(exc)


def quick_parser(doc, quick_help):
    """The studies' command line: the docstring's first line and ``--quick``."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=quick_help)
    return ap


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display: the charts are files)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path, dpi=110):
    """Lay out, write (its folder created) and close one chart."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def write_chart(plot, args, name, t0):
    """``plot(*args, IMG / name)``, then the line the studies end with (path, CPU s since t0)."""
    path = IMG / name
    plot(*args, path)
    print(f"\nwrote {path}; {time.process_time() - t0:.1f} CPU s")
