"""How every console command reports a failure: one line on stderr, exit status 2."""

from __future__ import annotations

import sys


def fail(prog: str, err: BaseException) -> int:
    """Print ``prog: error: message`` (argparse's form, on one line) and return 2."""
    message = " ".join(str(err).split())  # one line, whatever the exception says
    print(f"{prog}: error: {message}", file=sys.stderr)
    return 2
