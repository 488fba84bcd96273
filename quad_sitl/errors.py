"""One error type for bad user input: it names the file, the key, the value and what was expected.

The CLI turns it into one line on stderr and exit code 2, without a traceback.
"""

from __future__ import annotations


class InputError(Exception):
    """Bad user input (scenario, vehicle, model or param file, or a CLI argument)."""

    def __init__(self, source: str, key: str | None, value: object, expected: str):
        self.source = str(source)
        self.key = key
        self.value = value
        self.expected = expected
        super().__init__(self.message())

    def message(self) -> str:
        where = self.source if self.key is None else f"{self.source}: {self.key}"
        return f"{where}: got {self.value!r}, expected {self.expected}"


EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
