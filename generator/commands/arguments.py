"""argparse types shared by the sub-commands: each refuses a bad value with one clear line."""
from __future__ import annotations

import argparse


def integer_at_least(minimum: int):
    """The type of an integer option that must be >= minimum."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value
    return parse


positive_int = integer_at_least(1)
nonnegative_int = integer_at_least(0)
