"""Command-line parsing shared by the CLI and the tools: bad arguments end in one line and
exit code 2, nothing written."""

import argparse
from typing import NoReturn

from drake_insert.common.validation import OneLine

EXIT_BAD_INPUT = 2  # argparse's own code for a usage error


class OneLineArgumentParser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block) and exit code 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {OneLine(message)}\n")
