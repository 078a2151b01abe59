"""The exception of the sweep tools and the exit codes of ``terrain-soil-sweep``."""

from __future__ import annotations

__all__ = ['EXIT_INTERRUPTED', 'EXIT_REFUSED', 'INSTALL_HINT', 'SweepError']

#: Exit code for a spec, option or output folder that is refused.
EXIT_REFUSED = 2

#: What to install when Ray or pyarrow is missing.
INSTALL_HINT = "pip install 'terrain_soil[sweep]'"

#: Exit code after Ctrl-C (128 + SIGINT), as a shell reports it.
EXIT_INTERRUPTED = 130


class SweepError(RuntimeError):
    """A spec, option or output folder a sweep cannot use; the one-line message says why."""
