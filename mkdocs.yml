site_name: mustpass
site_description: Shortest walks through mandatory nodes, proved optimal, with learned search guidance
docs_dir: docs
site_dir: site
strict: true

exclude_docs: |
  _hooks.py

hooks:
  - docs/_hooks.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest

extra_css:
  - stylesheets/extra.css

nav:
  - Home: index.md
  - Solvers: solvers.md
  - Python API: api.md
  - Command line: cli.md
  - File formats: formats.md
  - Missions: missions.md
  - Replanning: replanning.md
  - HTTP service: service.md
  - The paper:
      - Data pipeline: pipeline.md
      - Learned probe: learned-probe.md
  - Benchmarks: benchmarks.md
  - Studies:
      - studies.md
      - Paper tables: studies/paper-tables.md
      - Per-graph probe: studies/per-graph-probe.md
      - General probe: studies/general-probe.md
      - Solver guidance: studies/solver-guidance.md
      - Labelling: studies/labelling.md
  - Developing: developing.md

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  not_found: warn

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            members_order: source
            filters: ["!^_"]
            heading_level: 3
