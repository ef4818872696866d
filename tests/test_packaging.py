"""Packaging: one place for the version (pyproject.toml), the license file and its declaration,
py.typed, and a citation file that parses and names the same version."""

from __future__ import annotations

import os
import re
from importlib import metadata

import pytest

import taichi_grains as tg

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def read(name: str) -> str:
    with open(os.path.join(ROOT, name), encoding="utf-8") as fh:
        return fh.read()


def pyproject() -> dict:
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    return tomllib.loads(read("pyproject.toml"))


def test_the_version_is_written_once_and_read_from_the_metadata():
    project = pyproject()["project"]
    assert tg.__version__ == metadata.version("taichi_grains") == project["version"]
    # No version literal in the package: __init__ asks the metadata.
    assert not re.search(r"__version__\s*=\s*['\"]", read("taichi_grains/__init__.py"))


def test_an_uninstalled_source_tree_reads_its_version_from_pyproject(monkeypatch):
    def missing(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "version", missing)
    assert tg._version() == pyproject()["project"]["version"]


def test_the_license_is_in_the_repository_and_declared_as_spdx():
    project = pyproject()["project"]
    assert project["license"] == "MIT"
    assert project["license-files"] == ["LICENSE"]
    assert read("LICENSE").startswith("MIT License")


def test_the_package_is_marked_typed_and_ships_the_marker():
    assert os.path.isfile(os.path.join(ROOT, "taichi_grains", "py.typed"))
    assert "py.typed" in pyproject()["tool"]["setuptools"]["package-data"]["taichi_grains"]


def test_the_citation_file_parses_and_names_this_version_and_the_paper():
    yaml = pytest.importorskip("yaml")
    cff = yaml.safe_load(read("CITATION.cff"))
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert cff["version"] == pyproject()["project"]["version"]
    assert cff["license"] == pyproject()["project"]["license"]
    (paper,) = cff["references"]
    assert " ".join(paper["title"].split()) == ("Role of cohesion in the formation of kink wave"
                                                " fronts in vibrofluidized granular materials")
    assert [a["family-names"] for a in paper["authors"]] == ["Yue", "Yan", "Huang"]
