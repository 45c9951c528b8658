"""`--help` that shows each option's real default.

argparse's ArgumentDefaultsHelpFormatter appends "(default: None)" to every
option whose default is decided elsewhere (a config class, a model's
metadata), and "(default: False)" to every flag. Here:

* an option whose argparse default is a value gets "(default: VALUE)";
* an option whose help already says its default (contains "default") is left
  as written: such a help text names the real value in words or numbers;
* None and flags (store_true / store_false) get nothing appended; their help
  says what happens when they are not given.

tests/test_cli_help_defaults.py runs every `--help` of train-estimator,
bundle and make-bundle and fails on "(default: None)".
"""
from __future__ import annotations

import argparse


class RealDefaultsHelpFormatter(argparse.HelpFormatter):
    """HelpFormatter appending "(default: X)" only where X is a real value the help does not state."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or "%(default)" in text:
            return text
        if action.default is None or action.default is argparse.SUPPRESS or isinstance(action.default, bool):
            return text
        if not action.option_strings and action.nargs not in (argparse.OPTIONAL, argparse.ZERO_OR_MORE):
            return text
        value = action.default
        if isinstance(value, (tuple, list)):
            value = " ".join(str(v) for v in value)
        return f"{text} (default: {str(value).replace('%', '%%')})"
