"""The documentation site (mkdocs.yml, docs/): it builds with `mkdocs build --strict`, its
tutorials' code runs, and its API page covers `empowerment.__all__`.

The build needs the `docs` extra (`pip install -e ".[docs]"`) and is skipped without it; the
check that docs/api.md names every public name needs nothing beyond the package."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import empowerment as emp

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def test_api_page_names_every_public_name():
    # Each name of empowerment.__all__ has a `::: empowerment.NAME` entry, or, for a function
    # documented by its defining path (its module has the same name), a `heading:` that says it.
    text = (DOCS / "api.md").read_text(encoding="utf-8")
    entries = set(re.findall(r"^::: empowerment\.([\w.]+)\s*$", text, flags=re.MULTILINE))
    headings = set(re.findall(r'^\s+heading: "empowerment\.([\w.]+)"\s*$', text, flags=re.MULTILINE))
    missing = sorted(n for n in emp.__all__ if n not in entries | headings)
    assert not missing, f"docs/api.md does not document {missing}: add a '::: empowerment.NAME' entry"


def test_gallery_page_shows_every_gallery_image():
    text = (DOCS / "gallery.md").read_text(encoding="utf-8")
    images = sorted(p.name for p in (DOCS / "gallery").iterdir() if p.suffix in (".png", ".gif"))
    assert images, "docs/gallery holds no images"
    missing = [name for name in images if f"(gallery/{name})" not in text]
    assert not missing, f"docs/gallery.md does not show {missing}"


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    for module in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python", "markdown_exec"):
        pytest.importorskip(module, reason="the docs extra is not installed (pip install -e '.[docs]')")
    out = tmp_path_factory.mktemp("site")
    # Material prints an end-of-life notice at start-up unless told not to (it is no warning
    # of the build's: --strict fails on those alone).
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    result = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(out)],
                            check=False, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, f"mkdocs build --strict failed:\n{result.stdout}\n{result.stderr}"
    assert "WARNING" not in result.stderr, result.stderr
    return out


def _page(site, path):
    return (site / path / "index.html").read_text(encoding="utf-8")


def test_site_builds_strict_with_the_api_and_the_cli(site):
    api = _page(site, "api")
    for name in ("generalized_empowerment", "kicked_cef", "controlled_lyapunov", "MeasureSpec",
                 "closed_loop_stability", "water_filling"):
        assert f'id="empowerment.{name}"' in api, name
    assert "ARGUMENTS" not in api  # the named measures' docstrings, completed at import time
    cli = _page(site, "cli")
    for command in ("value", "validate", "control", "stability", "landscape", "reproduce", "systems"):
        assert f'id="empowerment-{command}"' in cli, command
    assert "--samples" in cli and "--plan-horizon" in cli  # options, from the parsers themselves


def test_tutorials_ran_and_drew_their_figures(site):
    for page in ("getting-started", "concepts", "tutorials/own-system", "tutorials/landscapes",
                 "tutorials/swing-up"):
        html = _page(site, page)
        assert "data:image/png;base64," in html, f"{page} has no figure made at build time"
    # what the executed blocks printed
    assert re.search(r"upright \(for good\) from \d+\.\d+ s", _page(site, "getting-started"))
    assert re.search(r"holds: True", _page(site, "tutorials/stability-planner"))
    assert re.search(r"MuJoCo: +\d\.\d{9} nats", _page(site, "tutorials/gym-mujoco"))


def test_gallery_images_are_in_the_site(site):
    for image in (DOCS / "gallery").iterdir():
        assert (site / "gallery" / image.name).is_file(), image.name
