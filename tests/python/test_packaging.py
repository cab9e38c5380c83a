"""The package as installed: one version everywhere, optional dependencies named when missing."""

import importlib.metadata
import sys

import pytest

import mvmocap as mm
from mvmocap import cli
from mvmocap._extras import EXTRA_OF, MissingExtra, require
from mvmocap.viz import viewer


def test_the_version_is_the_one_in_cmakelists():
    assert importlib.metadata.version("mvmocap") == mm.__version__


def test_the_checked_in_stubs_are_generated_from_the_module():
    """python/mvmocap/_core.pyi is what pybind11-stubgen makes of the compiled module, nothing by hand."""
    import subprocess
    from pathlib import Path

    script = Path(__file__).parents[2] / "scripts" / "generate_stubs.py"
    run = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr


def test_a_missing_extra_is_named(monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun", None)  # as if rerun-sdk were not installed
    with pytest.raises(MissingExtra, match=r"the viewer needs the 'viewer' extra \(rerun is not installed\): "
                                           r"pip install 'mvmocap\[viewer\]'"):
        viewer.SkeletonLogger()


def test_every_extra_module_is_in_pyproject():
    import tomllib
    from pathlib import Path

    extras = tomllib.loads((Path(__file__).parents[2] / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for module, extra in EXTRA_OF.items():
        assert extra in extras and extra in extras["all"][0], (module, extra)
        assert require(module, "a test") is sys.modules[module]  # the test environment has every extra


def test_the_command_line_says_which_extra_a_command_needs(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pylsl", None)
    assert cli.main(["serve", "--lsl", "mvmocap"]) == 2
    assert "an LSL outlet needs the 'streams' extra" in capsys.readouterr().err
