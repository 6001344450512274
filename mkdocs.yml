site_name: auvdmpc
site_description: Distributed dual closed-loop MPC formation control of AUV fleets (Zhang et al., JMSE 2023)
repo_name: auvdmpc
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
  - pymdownx.highlight
  - pymdownx.inlinehilite

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            docstring_options:
              warn_unknown_params: true
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Scenario reference: scenario.md
  - Results: results.md
  - Metrics: metrics.md
  - Faults: faults.md
  - Sweeps: sweeps.md
  - Architecture: architecture.md
  - Decisions: decisions.md
  - API reference:
      - Overview: api/index.md
      - Running and results: api/runner.md
      - Scenarios: api/config.md
      - On-board stack: api/agent.md
      - Controllers: api/mpc.md
      - Observers: api/observers.md
      - Metrics: api/metrics.md
      - Figures: api/plots.md
      - Report: api/report.md
      - Experiments: api/experiments.md
