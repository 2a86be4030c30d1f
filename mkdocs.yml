# granograph documentation site: `mkdocs build --strict` (tests/test_docs_build.py runs it).
# Install the tools with `pip install -e '.[docs]'` (also part of '.[test]').
#
# The build fetches nothing: no object inventories of other projects, no theme
# or plugin that downloads, and the math is turned into MathML at build time
# (docs/_hooks/mathml.py), so the pages need no MathJax/KaTeX script either.
#
# API pages: one file per module in docs/api/, plus one line in the nav below.
# A page whose module is not in the source tree yet is left out of the build
# automatically (docs/_hooks/api_pages.py); see docs/api/index.md.
site_name: granograph
site_description: Statistical mechanics of static granular packings
docs_dir: docs
use_directory_urls: false
theme:
  name: readthedocs
  highlightjs: false
exclude_docs: |
  /_hooks/
hooks:
  - docs/_hooks/api_pages.py
  - docs/_hooks/mathml.py
  - docs/_hooks/roles.py
# Broken links and anchors fail the strict build. A page left out of the nav is
# only reported (mkdocs' default), so a new docs/*.md page never breaks the build;
# tests/test_docs_build.py checks that every API page is in the nav.
validation:
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false
nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - Conventions: conventions.md
  - Physics background: physics.md
  - Generating packings: generate.md
  - Graphs, heights, stresses: graphs.md
  - The Hessian: hessian.md
  - Ensembles and analysis: analysis.md
  - The study with friction: friction.md
  - Running on a cluster: cluster.md
  - Statistics: stats.md
  - Force network ensemble: fne.md
  - Figures: plot.md
  - File formats: io.md
  - Architecture: architecture.md
  - API reference:
      - api/index.md
      - granograph: api/granograph.md
      - granograph.packing, box: api/packing.md
      - granograph.contacts: api/contacts.md
      - granograph.voids: api/voids.md
      - granograph.heights: api/heights.md
      - granograph.stress: api/stress.md
      - granograph.clusters: api/clusters.md
      - granograph.generate: api/generate.md
      - granograph.hessian: api/hessian.md
      - granograph.io: api/io.md
      - granograph.stats: api/stats.md
      - granograph.ensemble: api/ensemble.md
      - granograph.analysis: api/analysis.md
      - granograph.fne: api/fne.md
      - granograph.plot: api/plot.md
      - granograph.study: api/study.md
