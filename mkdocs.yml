site_name: statetime
site_description: Validation and benchmarking harness for state-time simulation of impulse-driven spinning rigid bodies
docs_dir: docs
site_dir: out/site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Scenario files: scenarios.md
  - Reference:
      - Scenario keys: reference/scenario-keys.md
      - Command line: reference/cli.md
      - Python API: reference/api.md
  - Formulation: formulation.md
  - Architecture: architecture.md
  - Performance: performance.md
  - Findings: findings.md
  - Changelog: changelog.md
hooks:
  - docs/hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
# every link checked, anchors too: with strict, any of these fails the build (make docs)
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
