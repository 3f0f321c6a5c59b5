site_name: statetime
site_description: Validation and benchmarking harness for state-time simulation of impulse-driven spinning rigid bodies
docs_dir: docs
site_dir: out/site
strict: true
# pages as files (page.html, not page/), so that the site works opened from the file system too
use_directory_urls: false
exclude_docs: |
  *.py
theme:
  name: material
  font: false  # the system's fonts: no request to Google's servers (the site works offline)
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide: guide.md
  - Scenario files: scenarios.md
  - Reference:
      - Scenario keys: reference/scenario-keys.md
      - Command line: reference/cli.md
      - Python API: reference/api.md
      - Writing a plugin: reference/plugins.md
  - Formulation: formulation.md
  - Architecture: architecture.md
  - Performance: performance.md
  - Findings: findings.md
  - Changelog: changelog.md
extra_css:
  - assets/stylesheets/extra.css
extra:
  # the offline plugin's Worker shim, served with the site instead of from unpkg.com (its header says why)
  polyfills:
    - assets/javascripts/iframe-worker-shim.js
hooks:
  - docs/hooks.py
plugins:
  - search
  # navigation and search from file:// (out/site/index.html opened in a browser), as well as served
  - offline
  - mkdocstrings:
      handlers:
        python:
          paths: [out/api-layout]  # the installed layout (docs/hooks.py)
          options:
            # the house's docstrings (Sphinx roles, "name : type - description") in numpydoc's rendering
            extensions:
              - docs/griffe_house.py:HouseDocstrings
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
markdown_extensions:
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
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
