# The documentation site: `make docs` (or `mkdocs build --strict`) writes it into site/.
# The home page is README.md and contributing.md is CONTRIBUTING.md (tools/mkdocs_hooks.py adds
# them, their docs/ links made relative);
# docs/README.md, the index of the paper documents, is published as documents.md.
site_name: timebound
site_description: Robust tracking control with settling-time guarantees, in JAX
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  font: false  # no web fonts: the site works offline
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - tools/mkdocs_hooks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            docstring_options:
              # the docstrings document grouped arguments ("t, s, y, ref, d_hat: ...") and
              # types in the signatures' annotations, not in the docstrings
              warn_missing_types: false
              warn_unknown_params: false
              returns_multiple_items: false
            show_source: false
            show_root_heading: true
            heading_level: 3
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
  - pymdownx.highlight
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
nav:
  - Getting started: index.md
  - Scenario files:
      - Schema: scenario-schema.md
      - Block types: blocks.md
  - Campaigns and studies:
      - Campaign schema: campaign-schema.md
      - Study schema: study-schema.md
  - Papers:
      - Documents and citations: documents.md
      - gao2021: papers/gao2021.md
      - wang2024: papers/wang2024.md
      - auv2019: papers/auv2019.md
      - ptsmc2025: papers/ptsmc2025.md
      - zhao2010: papers/zhao2010.md
      - panda (not a paper): papers/panda.md
      - panda_mujoco (not a paper): papers/panda_mujoco.md
  - Settling-time bounds: settling-time-bounds.md
  - Certifying a guarantee: certify.md
  - API reference: api.md
  - Contributing (layers, block protocol): contributing.md
