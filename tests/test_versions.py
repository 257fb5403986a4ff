"""One version, reported by the package and the command line, in CITATION.cff and in the changelog; the
licence file is the one setup.cfg declares."""
import configparser
from pathlib import Path

import yaml

import od
from od.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _setup_cfg():
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg")
    return cfg["metadata"]


def test_one_version_everywhere(capsys):
    version = _setup_cfg()["version"]
    assert od.__version__ == version
    try:
        main(["--version"])
    except SystemExit as exc:
        assert exc.code == 0
    assert capsys.readouterr().out.strip() == f"odkit {version}"
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert str(cff["version"]) == version and cff["cff-version"] == "1.2.0"
    assert cff["license"] == _setup_cfg()["license"]
    assert all(ref["title"] and ref["year"] for ref in cff["references"])
    assert f"## {version} (" in (ROOT / "CHANGELOG.md").read_text()


def test_licence_file_matches_setup_cfg():
    licence = _setup_cfg()["license"]
    assert (ROOT / "LICENSE").read_text().splitlines()[0] == f"{licence} License"
