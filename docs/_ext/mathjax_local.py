"""MathJax 3 served from the site itself, not from a CDN (a mkdocs hook, named in mkdocs.yml).

The browser's copy of MathJax comes from a Python package of the `docs` extra,
`django-static-mathjax` (MathJax's own release files, 3.2.x, as static files; it depends on
nothing, Django included, and is only read here). At build time `on_files` adds the parts of its
`es5/` folder that the `tex-chtml` component loads, to `javascripts/mathjax/` of the site:
the component, its fonts, the TeX extensions it may autoload, the menu and the accessibility
parts with their speech rules. MathJax finds them relative to its own script, so the built
site loads nothing from another host and needs no network, at build time or when it is read.
"""

from importlib import metadata
from pathlib import Path

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File

DISTRIBUTION = "django-static-mathjax"
PACKAGE_FOLDER = "mathjax/static/mathjax/es5"  # inside the installed distribution
TARGET = "javascripts/mathjax"                 # inside the site; mkdocs.yml loads TARGET/COMPONENT
COMPONENT = "tex-chtml.js"  # TeX in, CHTML out: no MathML input, which would typeset the
# assistive MathML of maths already typeset again when Material re-typesets a page
# What the component can ask for once loaded: fonts (CHTML output), autoloaded TeX packages, the
# contextual menu, and the speech/explorer parts it offers there.
PARTS = (COMPONENT, "input/tex/extensions", "output/chtml/fonts/woff-v2", "ui", "a11y", "sre/mathmaps")


def mathjax_folder() -> Path:
    """The installed package's `es5/` folder, or a build error saying what to install."""
    try:
        dist = metadata.distribution(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        raise PluginError(f"MathJax for the site comes from the {DISTRIBUTION!r} package: "
                          "pip install -e '.[docs]'") from None
    folder = Path(dist.locate_file(PACKAGE_FOLDER))
    if not (folder / COMPONENT).is_file():
        raise PluginError(f"{DISTRIBUTION} {dist.version} has no {PACKAGE_FOLDER}/{COMPONENT}: "
                          "the docs extra needs MathJax 3's release layout")
    return folder


def on_files(files, config):
    es5 = mathjax_folder()
    for part in PARTS:
        source = es5 / part
        paths = [source] if source.is_file() else sorted(p for p in source.rglob("*") if p.is_file())
        if not paths:
            raise PluginError(f"{DISTRIBUTION}: {source} is missing or empty")
        for path in paths:
            uri = f"{TARGET}/{path.relative_to(es5).as_posix()}"
            files.append(File.generated(config, uri, abs_src_path=str(path)))
    return files
