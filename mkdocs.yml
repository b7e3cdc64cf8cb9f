# The documentation site: .venv/bin/mkdocs build --strict -d /tmp/site (or mkdocs serve).
# tests/test_docs.py builds it in the fast tier. docs/hooks.py serves the committed figures
# (analysis/figures), the notebooks (analysis/notebooks) and CHANGELOG.md without copies.
site_name: valvesim
site_description: An FMI 2.0 co-simulation of an intervention AUV learning valve turning by demonstration (Carrera et al., OCEANS 2013)
docs_dir: docs
site_dir: site
exclude_docs: |
  hooks.py
hooks:
  - docs/hooks.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: false
            separate_signature: false
  - mkdocs-jupyter:
      include: ["*.ipynb"]
      execute: false
      include_source: false
      cache: false

# every problem is a warning, and --strict makes every warning an error
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Commands:
      - commands/index.md
      - Running scenarios: commands/run.md
      - Sweeps: commands/sweep.md
      - Learning by demonstration: commands/learning.md
      - Vision tools: commands/vision.md
      - Plots, figures, regression: commands/analysis.md
      - Replaying a run in 3-D: commands/replay.md
      - Export: commands/export.md
      - Benchmarks: commands/bench.md
  - File formats:
      - System: formats/system.md
      - Scenario: formats/scenario.md
      - Results folder: formats/results.md
      - Sweep: formats/sweep.md
      - Golden traces: formats/golden.md
      - Demonstrations and skills: formats/demonstrations.md
      - Noise model: formats/noise-model.md
      - SSP archives: formats/ssp.md
      - The replay mapping: formats/replay.md
  - The model:
      - model/index.md
      - Vehicle and autopilot: model/vehicle.md
      - Arm and hierarchy: model/arm.md
      - The valve task: model/task.md
      - DMP: model/dmp.md
      - Perception: model/perception.md
      - Valve and turn: model/valve.md
      - The realistic world: model/realistic.md
      - Methods and their fixes: model/methods.md
      - Parameters and sources: model/sources.md
  - Experiments:
      - experiments/index.md
      - The foundation: experiments/foundation.md
      - Learning by demonstration: experiments/grasp.md
      - Perception: experiments/perception.md
      - The paper's experiments: experiments/paper.md
      - How often, where it breaks: experiments/monte-carlo.md
      - The valve turn: experiments/valve-turn.md
      - The notebooks: experiments/notebooks.md
      - "Notebook: Fig. 3 and 4": notebooks/fig3_4_dmp_2d.ipynb
      - "Notebook: Fig. 9 to 12": notebooks/fig9_12_valve_grasp.ipynb
      - "Notebook: Fig. 13 and 14": notebooks/fig13_14_valve_grasp_perturbed.ipynb
      - "Notebook: sweeps": notebooks/sweeps.ipynb
  - Guides:
      - Writing a unit: guides/writing-a-unit.md
      - Third-party FMUs in valvesim: guides/third-party-fmus.md
      - valvesim's FMUs in another master: guides/other-masters.md
  - Tests: tests.md
  - Design notes: design-notes.md
  - Code layout: layout.md
  - API reference:
      - api/index.md
      - Orchestrator: api/orchestrator.md
      - Unit framework: api/framework.md
      - Shared models: api/lib.md
      - Unit cores: api/units.md
  - Changelog: CHANGELOG.md
