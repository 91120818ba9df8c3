site_name: smc_mj
site_description: A validation harness for robust sliding-mode control (UDE, EID, DO, delta operator) on MuJoCo plants
strict: true
docs_dir: docs
theme:
  name: material
  font: false          # no web fonts: the site works offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - attr_list
  - md_in_html
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js
plugins:
  - search
  - gen-files:
      scripts:
        - docs/gen_pages.py
  - literate-nav:
      nav_file: SUMMARY.md
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
nav:
  - Getting started: index.md
  - Using it: usage.md
  - Concepts:
      - concepts.md
      - Verdicts, bands and bounds: verdicts.md
      - The thesis ledger: ledger.md
      - Actuators as built: actuators.md
  - Chapters:
      - "Chapter 2: SMC with the UDE": chapters/ch2.md
      - "Chapter 3: the observer-controller": chapters/ch3.md
      - "Chapter 4: SMC + EID (ABS)": chapters/ch4.md
      - "Chapter 5: SMC + DO (steering)": chapters/ch5.md
      - "Chapter 6: the delta-operator design": chapters/ch6.md
      - "Beyond the thesis: mismatched disturbances": chapters/mismatched.md
  - Robustness margins and tuning: margins.md
  - Baselines beside the thesis: baselines.md
  - ABS rig and active steering: abs_steering.md
  - Use it on your own model: own_model.md
  - Validate your own controller: own_controller.md
  - CLI reference: cli.md
  - Documentation, examples and checks: checks.md
  - Architecture: architecture.md
  - API reference: reference/
exclude_docs: |
  gen_pages.py
