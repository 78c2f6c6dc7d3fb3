site_name: tweenkit
site_description: Fill in the missing frames of skeletal animation (BVH, USD, glTF, FBX)
docs_dir: docs
site_dir: site
strict: true
hooks:
  - docs/hooks/cli_reference.py
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Completing clips: completing.md
  - Methods: methods.md
  - Formats: formats.md
  - Retargeting and maps: retargeting.md
  - Batch and CI: batch-ci.md
  - Dask clusters: cluster.md
  - Viewer, server and HTTP API: viewer-server.md
  - The report: report.md
  - Python API: python-api.md
  - CLI reference: cli.md
  - Model card: model-card.md
  - Training and the benchmark: training.md
  - Benchmarks: benchmarks.md
  - Changelog: changelog.md
exclude_docs: |
  hooks/
not_in_nav: |
  history/*.md
  results/*.md
  rules/*
markdown_extensions:
  - tables
  - admonition
  - attr_list
  - pymdownx.superfences
  - pymdownx.snippets:
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            heading_level: 3
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
