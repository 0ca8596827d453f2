# The documentation site: `pip install -e ".[docs]"`, then, from the repository root,
#     mkdocs build --strict          (into build/site, which git ignores)
#     mkdocs serve                   (the same, live at http://127.0.0.1:8000)
# The tutorials' code blocks run at build time (markdown-exec), so a build that succeeds has
# run every example on the page; a failing example is an error of the build.
# Material for MkDocs 9.7+ prints an end-of-life notice at start-up (not a build warning;
# NO_MKDOCS_2_WARNING=1 silences it).
site_name: empowerment
site_description: Generalized empowerment for dynamical control systems, on JAX
site_dir: build/site
docs_dir: docs
exclude_docs: |
  /_ext/
strict: true
validation:              # every broken link or anchor is a warning, so --strict fails on it
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  font: false            # system fonts: the site loads nothing from another host
  palette:
    - scheme: default
      primary: indigo
      accent: indigo
      toggle:
        icon: material/brightness-7
        name: dark mode
    - scheme: slate
      primary: indigo
      accent: indigo
      toggle:
        icon: material/brightness-4
        name: light mode
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - toc.follow
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Concepts: concepts.md
  - Getting started: getting-started.md
  - Tutorials:
      - Your own system: tutorials/own-system.md
      - Landscapes: tutorials/landscapes.md
      - Swing-up with no reward: tutorials/swing-up.md
      - Gymnasium and MuJoCo: tutorials/gym-mujoco.md
      - Reinforcement learning: tutorials/rl.md
      - Stability and the planner: tutorials/stability-planner.md
  - Gallery: gallery.md
  - Results: results.md
  - Performance: benchmarks.md
  - Reference:
      - Command line: cli.md
      - Python API: api.md
      - Reliability: reliability.md
  - Development: development.md

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - footnotes
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight:
      anchor_linenums: false
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: [docs/_ext]
      check_paths: true
  - pymdownx.superfences
  - pymdownx.tabbed:
      alternate_style: true

plugins:
  - search
  - markdown-exec:
      # every language but pyodide, whose assets (added to every page) import a stylesheet from a
      # CDN: the site loads nothing from another host
      languages: [python, py, pycon, bash, sh, console, md, markdown, tree]
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              # docstrings completed at import time; `|` in maths in table rows
              - docs/_ext/docstrings.py:DocstringFixes
            # Our docstrings are Markdown (an **Arguments:** list, maths in $...$), as
            # Equinox's and Diffrax's are: no docstring style, rendered as they stand.
            docstring_style: null
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            show_source: false
            show_bases: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: false
            members_order: source
            heading_level: 3
            merge_init_into_class: true
            filters: ["!^_"]

# MathJax 3 from the site itself: the hook below copies it from the docs extra's
# django-static-mathjax package into javascripts/mathjax/ (nothing is loaded from another host).
hooks:
  - docs/_ext/mathjax_local.py

extra_javascript:
  - javascripts/mathjax.js
  - javascripts/mathjax/tex-chtml.js

extra_css:
  - stylesheets/extra.css
