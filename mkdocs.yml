# The documentation site: the pages of docs/, an API reference generated from
# the numpydoc docstrings (mkdocstrings, read statically by griffe: nothing is
# imported or compiled) and the notebook pages, executed at build time to show their
# outputs (docs/hooks/tour.py).  Build: pip install -e ".[docs]" && mkdocs build --strict
site_name: nsvctl
site_description: Disturbance-observer-based terminal sliding mode attitude control of a near-space vehicle, as python-control blocks
docs_dir: docs
site_dir: site
strict: true
nav:
  - Home: index.md
  - Guide:
      - Install and dependencies: install.md
      - The paper scenario, in Python and on the command line: usage.md
      - The plant: model.md
      - Reading the paper: reading.md
      - Decisions and the paper scenario: decisions.md
      - Compiled blocks and the loop compiler: engine.md
      - Performance, measured: performance.md
      - TSM against LQR: comparison.md
      - The winged-cone vehicle: winged_cone.md
      - Lemma 1 bounds: bounds.md
      - Robustness campaigns: campaigns.md
      - Tuning on a robust objective: tuning.md
      - Damaged files and careless input: safety.md
      - A tour (notebook): tour.md
      - A loop of one's own, as a python-control user (notebook): python_control_user.md
      - Package layout and upgrading from 0.2.0: layout.md
  - API reference:
      - Blocks and loops: api/core.md
      - Simulating: api/simulation.md
      - The NSV and the winged cone: api/vehicles.md
      - Studies: api/analysis.md
      - Figures: api/results.md
      - Files, checks and extras: api/files.md
hooks:
  - docs/hooks/api.py
  - docs/hooks/roles.py
  - docs/hooks/tour.py
exclude_docs: |
  hooks/
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # paths: set by docs/hooks/api.py (the sources laid out as installed)
          options:
            extensions: [docs/hooks/griffe_nsvctl.py]
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
