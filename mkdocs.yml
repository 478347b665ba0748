# The docs site: pip install -e '.[docs]' && mkdocs build --strict (or mkdocs serve).
# tests/test_docs.py builds it with --strict, so a broken link or reference fails the suite.
site_name: esnsweep
site_description: JAX-batched hyperparameter sweeps of echo state networks
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - toc.follow
    - content.code.copy
  palette:
    primary: indigo
markdown_extensions:
  - admonition
  - def_list
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            heading_level: 2
hooks:
  - docs/hooks.py
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Your own data:
      - Tutorial: own-data.md
      - The data task: data.md
  - Sweeps and Hydra: sweeps.md
  - On a cluster: cluster.md
  - At scale: at-scale.md
  - Results and notebooks: results.md
  - Reports: reports.md
  - Reliability: reliability.md
  - Speed: speed.md
  - Reproducing the papers: reproducing.md
  - The science:
      - science/index.md
      - The shared ESN core: science/esn.md
      - Motor primitives: science/motor.md
      - Robot navigation: science/navigation.md
      - The field's benchmarks: science/benchmarks.md
      - Choices and deviations: science/deviations.md
  - Reference:
      - Configuration: reference/configuration.md
      - Python API: reference/api.md
      - Glossary: glossary.md
  - Layout and adding a study: layout.md
