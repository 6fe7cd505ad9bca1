site_name: warehouse-marl
site_description: Multi-agent RL for the Robotic Warehouse (RWARE), built from TorchRL parts
docs_dir: docs
# docs/_hooks/public_api.py turns each API page's placeholder into the package's public names.
hooks:
  - docs/_hooks/public_api.py
exclude_docs: |
  _hooks/
# Every link problem (a missing page, file or anchor) is a warning, so `mkdocs build --strict` fails on it.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            # Docstrings that group parameters ("fps, cell_size: ...") or leave types to the
            # signature are fine prose; griffe's style warnings would fail the strict build on them.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_root_heading: true
            show_source: false
            members_order: source
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environments:
      - RWARE: environments/rware.md
      - MPE and VMAS: environments/mpe-vmas.md
      - Continuous warehouse: environments/continuous.md
      - Unity ML-Agents: environments/unity.md
      - From other TorchRL code: environments/interop.md
      - Your own environment: environments/custom.md
  - Algorithms and training: algorithms.md
  - The centralised planner: planner.md
  - Configuration: configuration.md
  - Studies and reports: studies.md
  - Hyperparameter search: tuning.md
  - Results: results.md
  - Benchmarks: benchmarks.md
  - Reproducing the paper: paper.md
  - Examples: examples.md
  - Notebooks: notebooks.md
  - Architecture: architecture.md
  - API reference:
      - Overview: api/index.md
      - warehouse_marl.envs: api/envs.md
      - warehouse_marl.modules: api/modules.md
      - warehouse_marl.algorithms: api/algorithms.md
      - warehouse_marl.training: api/training.md
      - warehouse_marl.reporting: api/reporting.md
