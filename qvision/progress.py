"""Progress bars that a log can hold: on a terminal a live bar, elsewhere (a file, a pipe, CI)
its first and last line only, not a line every tenth of a second.

>>> import io
>>> log = io.StringIO()
>>> with progress_bar(total=1000, desc="work", file=log) as bar:
...     for _ in range(1000):
...         bar.update(1)
>>> log.getvalue().count("work")
2
"""

from __future__ import annotations

import sys

__all__ = ["progress_bar"]


def progress_bar(*args, **kwargs):
    """:class:`tqdm.tqdm` with the same arguments; where its file (stderr by default) is not
    a terminal, it writes when it starts and when it ends."""
    from tqdm import tqdm

    stream = kwargs.get("file") or sys.stderr
    if not getattr(stream, "isatty", lambda: False)():
        kwargs.setdefault("mininterval", float("inf"))
    return tqdm(*args, **kwargs)
