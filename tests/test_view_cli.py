"""``view --screenshot`` is refused before the server starts when it cannot work, and the
viewer extra brings what it needs."""

from __future__ import annotations

import os
import sys
from importlib import metadata

import pytest

pytest.importorskip("viser")

from newtonapf.cli import main  # noqa: E402
from newtonapf.scenes import __path__ as _scenes  # noqa: E402
from newtonapf.viewer import app, screenshot  # noqa: E402

SCENE = os.path.join(list(_scenes)[0], "paper_test2.toml")


@pytest.fixture
def no_server(monkeypatch):
    """Loading the scene or starting the server fails the test: the check comes first."""
    def forbidden(*_a, **_k):
        raise AssertionError("started before --screenshot was checked")

    monkeypatch.setattr(app, "start_server", forbidden)
    monkeypatch.setattr(app, "load_scene", forbidden)


def test_screenshot_without_playwright_is_refused_before_the_server(no_server, monkeypatch,
                                                                     capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "playwright", None)  # import playwright fails
    monkeypatch.setitem(sys.modules, "playwright.sync_api", None)
    code = main(["view", SCENE, "--screenshot", str(tmp_path / "out.png")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert err.startswith("newtonapf: error: --screenshot: needs playwright: "
                          "pip install 'newtonapf[viewer]'")


def test_screenshot_without_chromium_is_refused_before_the_server(no_server, monkeypatch,
                                                                   capsys, tmp_path):
    pytest.importorskip("playwright")
    monkeypatch.setattr(screenshot, "find_chromium", lambda: None)
    code = main(["view", SCENE, "--screenshot", str(tmp_path / "out.png")])
    err = capsys.readouterr().err
    assert code == 2 and "--screenshot: needs Chromium: apt-get install -y chromium" in err


def test_the_viewer_extra_installs_playwright():
    requires = metadata.requires("newtonapf") or []
    viewer = {r.split(";")[0].split(">")[0].split("=")[0].strip()
              for r in requires if "extra == \"viewer\"" in r.replace("'", "\"")}
    assert {"viser", "playwright"} <= viewer, requires
