"""The exceptions of the bag tools and the exit code of a refusal."""

from __future__ import annotations

__all__ = ['EXIT_REFUSED', 'BagEvalError', 'BagMetadataError']

#: Exit code of ``terrain-soil-eval`` for a bag or option it refuses.
EXIT_REFUSED = 2


class BagEvalError(RuntimeError):
    """A bag or option the evaluator cannot use; the one-line message says what the bag holds."""


class BagMetadataError(BagEvalError):
    """A bag folder whose ``metadata.yaml`` is missing or cannot be parsed."""
