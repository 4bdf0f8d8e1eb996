"""Flag parsing shared by the `juicer-*` commands."""

from __future__ import annotations

import sys
from collections.abc import Sequence

import draccus


def parse_flags[T](config_class: type[T], args: Sequence[str] | None = None) -> T:
    """draccus parsing that ends a bad value with its own message, not a traceback.

    draccus wraps the error a config raises (an unknown task with the valid ones listed, say) in
    "Couldn't instantiate class …", which alone says nothing a user can act on.
    """
    try:
        return draccus.parse(config_class, args=args)
    except draccus.utils.ParsingError as e:
        cause: BaseException = e
        while cause.__cause__ is not None:
            cause = cause.__cause__
        prog = sys.argv[0].rsplit("/", 1)[-1] or "juicer"
        raise SystemExit(f"{prog}: {cause}") from e
