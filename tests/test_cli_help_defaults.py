"""`--help` of train-estimator, bundle and make-bundle shows each option's real default, never "(default: None)"."""
from __future__ import annotations

import re

import pytest

from equitac_sdk.cli import build_parser
from equitac_sdk.guards.unknown_object import DEFAULT_THRESHOLD
from equitac_sdk.training.estimator_config import EstimatorTrainConfig

DEFAULTS = EstimatorTrainConfig()


def option_help(command: str) -> dict[str, str]:
    """--option -> its help text (one line, whitespace collapsed) from `equitac COMMAND --help`."""
    parser = build_parser(command)
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    text = sub.choices[command].format_help()
    entries = re.split(r"\n(?=  -)", text.split("options:", 1)[1])
    out = {}
    for entry in entries:
        m = re.match(r"\s*(?:-\w, )?(--[\w-]+)", entry)
        if m:
            out[m.group(1)] = " ".join(entry.split())
    return out


@pytest.mark.parametrize("command", ["train-estimator", "bundle", "make-bundle"])
def test_no_option_prints_a_default_of_none(command):
    helps = option_help(command)
    assert len(helps) >= 8
    for option, text in helps.items():
        assert "(default: None)" not in text and "(default: False)" not in text, (command, option, text)
        assert text.count("(default:") <= 1 and "default: ...) (default" not in text, (command, option, text)


def test_train_estimator_shows_the_schedule_and_the_gate():
    helps = option_help("train-estimator")
    for option, value in (("--epochs", DEFAULTS.epochs), ("--steps-per-epoch", DEFAULTS.steps_per_epoch),
                          ("--batch-size", DEFAULTS.batch_size), ("--lr", DEFAULTS.lr), ("--seed", DEFAULTS.seed),
                          ("--threads", DEFAULTS.threads), ("--preset", DEFAULTS.preset),
                          ("--max-check-error-deg", 3.0), ("--check-angles", 16)):
        assert helps[option].endswith(f"(default: {value})"), (option, helps[option])
    assert "the shipped GelSight calibration" in helps["--reconstructor"]
    assert "default: 1 when there are 3 frames or more, else 0" in helps["--holdout-frames"]
    assert "(default" not in helps["--write-even-if-inaccurate"]  # a flag: its help says when to give it


def test_make_bundle_and_bundle_show_their_real_defaults():
    mb = option_help("make-bundle")
    assert mb["--object"].endswith("(default: key)") and mb["--epochs"].endswith(f"(default: {DEFAULTS.epochs})")
    assert mb["--contact-threshold"].endswith("(default: 12.0)") and mb["--frame-hw"].endswith("(default: 240 320)")
    assert mb["--steps-per-epoch"].endswith(f"(default: {DEFAULTS.steps_per_epoch})")
    b = option_help("bundle")
    assert b["--signature-threshold"].endswith(f"(default: {DEFAULT_THRESHOLD})")
    assert "default: the estimator's training object" in b["--name"]
    assert "default: the background's size" in b["--reconstruct-hw"]
