site_name: tui-irl
site_description: A terminal laboratory for interactive reinforcement learning.
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
hooks:
  - tools/mkdocs_hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Set-up: install.md
  - Tutorial: tutorial.md
  - How-to:
      - The terminal app: how-to/app.md
      - Replay: how-to/replay.md
      - Compare and export: how-to/compare.md
      - Sweeps: how-to/sweeps.md
      - Studies: how-to/studies.md
      - Serving to a browser: how-to/serving.md
      - The pygame window: how-to/window.md
      - The Python API: how-to/python.md
  - Reference:
      - Command line: reference/cli.md
      - Commands and options: reference/commands.md
      - Layouts: reference/layouts.md
      - Log format: reference/log-format.md
      - Log fields: reference/log-schema.md
      - Metrics: reference/metrics.md
      - Bounds: reference/bounds.md
      - "API: tui_irl.core": reference/api/core.md
      - "API: tui_irl.session": reference/api/session.md
      - "API: tui_irl.analysis": reference/api/analysis.md
  - Explanation:
      - Feedback modes: explanation/feedback-modes.md
      - Teachers: explanation/teachers.md
      - The reference study reproduced: explanation/reference-study.md
      - Design decisions: explanation/design.md
      - Speed: explanation/speed.md
      - Reliability: explanation/reliability.md
  - Development: development.md
