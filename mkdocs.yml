site_name: stickslip
site_description: A fast finite-element simulator of drill-string torsional stick-slip, with a Gymnasium environment for control
docs_dir: docs
site_dir: site
strict: true
# only the pages and what they show are published: not the build's hooks, logs or raw data files
exclude_docs: |
  *.py
  *.log
  *.json
  *.csv

theme:
  name: material
  # the system's fonts: the site loads nothing from another host (no Google Fonts)
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model: model.md
  - "Coupled axial–torsional model (RGD)": rgd.md
  - The paper, reproduced: paper.md
  - Environments:
      - envs/index.md
      - stickslip/DrillString-v0: envs/drillstring-v0.md
      - The scenario suite: envs/scenarios.md
      - The sensor model: sensors.md
  - Benchmark:
      - The benchmark suite: suite.md
      # docs/hooks.py drops this entry while the generated file does not exist
      - Leaderboard: benchmark/leaderboard.md
      - "Ranking and reproducing it": benchmark/ranking.md
      - "Generalisation (the old committed agents)": benchmark/generalisation/generalise.md
      - "The race's ablation": benchmark/ablation.md
      - "Budgets from learning curves": benchmark/curves.md
      - "Earlier benchmark (DrillString-v0)": benchmark/report.md
  - Training and scale-out:
      - Training with other libraries: other-libraries.md
      - Training with RLlib: rllib.md
      - "Memory: history, recurrent agents, the downhole freeze": memory.md
      - Running on a cluster: cluster.md
      - Speed and profiling: speed.md
  - API reference:
      - api/index.md
      - stickslip.model: api/model.md
      - stickslip.env: api/env.md
      - stickslip.scenarios: api/scenarios.md
      - stickslip.vector: api/vector.md
      - stickslip.distributed: api/distributed.md
      - stickslip.sb3: api/sb3.md
      - stickslip.wrappers: api/wrappers.md
      - stickslip.metrics: api/metrics.md
      - stickslip.controllers: api/controllers.md
      - stickslip.evaluation: api/evaluation.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences

# the equations are converted to MathML at build time (docs/hooks.py, latex2mathml): no script, no CDN
extra_css:
  - stylesheets/extra.css

hooks:
  - docs/hooks.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [envs]
          options:
            # the package's docstrings are prose with reST-style roles, not numpy/google sections
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
            # the config dataclasses' defaults are expressions reading _native.DEFAULTS: docs/hooks.py
            # tables every field with its value instead (ConfigTables, a griffe extension)
            show_attribute_values: false
            extensions:
              - docs/hooks.py:ConfigTables

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
