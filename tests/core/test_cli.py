"""The `nsm` entry point: logging to stderr with -v/-q, and a start-up that imports little."""

from __future__ import annotations

import logging
import subprocess
import sys

import pytest

from nsm_core.assets import EXAMPLES_DIR
from nsm_core.cli import configure_logging, main


@pytest.fixture(autouse=True)
def restore_level():
    logger = logging.getLogger("nsm_core")
    level = logger.level
    yield
    logger.setLevel(level)


def test_library_log_goes_to_stderr_and_output_to_stdout(capsys):
    assert main(["pattern", "validate", str(EXAMPLES_DIR / "tee.json")]) == 0
    logging.getLogger("nsm_core.model.train").info("epoch 1/1: fine")
    out, err = capsys.readouterr()
    assert out.strip().endswith("tee.json: ok")
    assert "INFO nsm_core.model.train: epoch 1/1: fine" in err and "epoch" not in out


@pytest.mark.parametrize("flags, shown, hidden", [
    ([], ["info"], ["debug"]),
    (["-v"], ["debug", "info"], []),
    (["-q"], ["warning"], ["info", "debug"]),
])
def test_verbosity_flags(capsys, flags, shown, hidden):
    assert main([*flags, "pattern", "validate", str(EXAMPLES_DIR / "tee.json")]) == 0
    log = logging.getLogger("nsm_core.some.module")
    log.debug("debug")
    log.info("info")
    log.warning("warning")
    err = capsys.readouterr().err
    for word in shown:
        assert f": {word}\n" in err
    for word in hidden:
        assert f": {word}\n" not in err


def test_configuring_twice_adds_one_handler():
    configure_logging()
    configure_logging(verbose=True)
    handlers = logging.getLogger("nsm_core").handlers
    assert sum(type(h).__name__ == "_StderrHandler" for h in handlers) == 1


@pytest.mark.parametrize("args", [["--help"],
                                  ["pattern", "validate", str(EXAMPLES_DIR / "tee.json")]])
def test_quick_commands_import_neither_torch_nor_the_solver(args):
    code = ("import sys, runpy; sys.argv = ['nsm'] + sys.argv[1:]\n"
            "try:\n    runpy.run_module('nsm_core.cli', run_name='__main__')\n"
            "except SystemExit:\n    pass\n"
            "print('HEAVY:' + ','.join(m for m in ('torch', 'warp', 'newton', 'scipy')"
            " if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                         check=True).stdout
    assert out.splitlines()[-1] == "HEAVY:"
