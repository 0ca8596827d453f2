"""The documentation site (mkdocs.yml, docs/): it builds with `mkdocs build --strict`, its
tutorials' code runs, its API page covers `empowerment.__all__`, and it loads nothing from
another host: MathJax is the site's own copy (docs/_ext/mathjax_local.py), and the maths is
typeset by it (checked in a headless Chromium where one is installed).

The build needs the `docs` extra (`pip install -e ".[docs]"`) and is skipped without it; the
check that docs/api.md names every public name needs nothing beyond the package."""

import os
import re
import shutil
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


# Elements whose src/href the browser loads (not <a>, which it only links to), and a URL that
# names another host: a scheme with "//" or a protocol-relative "//host".
LOADING_TAGS = re.compile(r"<(script|link|img|iframe|source|audio|video|embed|object|track)\b[^>]*>", re.IGNORECASE)
LOADED_URL = re.compile(r"""\b(?:src|href|data|poster|srcset)\s*=\s*(["'])(.*?)\1""", re.IGNORECASE | re.DOTALL)
CSS_URL = re.compile(r"""@import\s+(?:url\()?\s*["']?([^"')\s;]+)|url\(\s*["']?([^"')]+)""", re.IGNORECASE)
OTHER_HOST = re.compile(r"^\s*(?:[a-z][a-z0-9+.-]*:)?//", re.IGNORECASE)


def test_site_loads_nothing_from_another_host(site):
    external = []
    for page in sorted(site.rglob("*.html")):
        for tag in LOADING_TAGS.finditer(page.read_text(encoding="utf-8")):
            if tag.group(1).lower() == "link" and re.search(r"""rel=["']?(prev|next|canonical|alternate)""", tag.group(0)):
                continue  # navigation between pages, nothing loaded
            external += [f"{page.relative_to(site)}: {m.group(2)}" for m in LOADED_URL.finditer(tag.group(0))
                         if any(OTHER_HOST.match(u) for u in m.group(2).split(","))]
    for sheet in sorted(site.rglob("*.css")):
        for m in CSS_URL.finditer(sheet.read_text(encoding="utf-8", errors="replace")):
            url = m.group(1) or m.group(2)
            if OTHER_HOST.match(url):
                external.append(f"{sheet.relative_to(site)}: {url}")
    assert not external, "the site loads from another host:\n" + "\n".join(external[:20])


def _scripts(html):
    return re.findall(r"""<script\b[^>]*\bsrc=["']([^"']+)["']""", html)


def test_maths_is_typeset_by_the_sites_own_mathjax(site):
    html = _page(site, "concepts")
    assert html.count('class="arithmatex"') > 20  # the page's maths, marked for MathJax
    scripts = _scripts(html)
    component = [s for s in scripts if s.endswith("javascripts/mathjax/tex-chtml.js")]
    assert len(component) == 1, scripts
    assert scripts.index(component[0]) > scripts.index("../javascripts/mathjax.js")  # configured first
    mathjax = site / "javascripts" / "mathjax"
    assert (site / "concepts" / component[0]).resolve() == (mathjax / "tex-chtml.js").resolve()
    assert (mathjax / "tex-chtml.js").stat().st_size > 500_000
    # what the component loads relative to itself: its fonts and the TeX packages it autoloads
    assert len(list((mathjax / "output" / "chtml" / "fonts" / "woff-v2").glob("*.woff"))) > 10
    assert (mathjax / "input" / "tex" / "extensions" / "ams.js").is_file()


@pytest.mark.skipif(not (shutil.which("chromium") or shutil.which("chromium-browser")),
                    reason="no headless Chromium here (apt-get install chromium) to typeset a page")
def test_maths_renders_in_a_browser(site):
    # The concepts page in a headless Chromium, from the built files (file://: no server, no
    # network): every maths span becomes one MathJax CHTML container (a second typeset, as
    # Material's page hook makes, must not typeset the first one's assistive MathML again), and
    # none is an error.
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    url = (site / "concepts" / "index.html").as_uri()
    r = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=20000",
                        "--dump-dom", url], check=False, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    spans = _page(site, "concepts").count('class="arithmatex"')
    assert r.stdout.count("<mjx-container") == spans > 20
    assert "<mjx-merror" not in r.stdout
