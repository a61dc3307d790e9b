"""Small shared pieces: the command-line error and exit-code convention."""
from .cli import (EXIT_BAD_INPUT, EXIT_OK, EXIT_PARTIAL, CLIError, InputError,
                  cli_main, report)

__all__ = ['EXIT_OK', 'EXIT_BAD_INPUT', 'EXIT_PARTIAL', 'InputError', 'CLIError',
           'cli_main', 'report']
