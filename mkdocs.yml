site_name: sb3-noisy-a3c
site_description: NoisyA3C for Stable-Baselines3 and a robosuite cup-handover environment
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
exclude_docs: |
  griffe_sphinx_roles.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - autorefs
  # the API reference (docs/api/): read from the source by griffe's static analysis, so the build imports neither
  # the packages nor robosuite, torch or a display
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx  # SB3's ":param x:" docstrings
            extensions:
              - docs/griffe_sphinx_roles.py:SphinxRoles  # :class:`X` roles shown as `X`
            allow_inspection: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            members_order: source
            heading_level: 2
            filters: ["!^_[^_]"]
            show_if_no_docstring: true  # every public name, documented or not (constants, SB3-style aliases)
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Installation: installation.md
  - Architecture: architecture.md
  - Modules:
      - NoisyA3C: modules/noisy_a3c.md
      - NoisyPPO: modules/noisy_ppo.md
      - NoisyRecurrentPPO: modules/noisy_recurrent_ppo.md
      - Parallel learners: modules/parallel.md
      - Fast Atari: modules/atari.md
      - NoisyLinear and noise: modules/noisy_linear.md
      - Presets: modules/presets.md
      - Handover scene and pose pipeline: modules/robot.md
      - Servo and handover control: modules/control.md
  - Guides:
      - Which setting for which task: settings.md
      - Callbacks and logging with parallel learners: callbacks.md
      - Files from other people: security.md
  - Command line: cli.md
  - Benchmarks: benchmarks.md
  - API reference:
      - Overview: api/index.md
      - Algorithms: api/algorithms.md
      - NoisyLinear and noise: api/noisy.md
      - Policies: api/policies.md
      - Presets, experiments, hyperparameters: api/presets.md
      - Parallel learners: api/parallel.md
      - Environments, Atari, callbacks: api/common.md
      - Reports: api/report.md
      - Command line and rl-zoo: api/command_line.md
      - Handover scene, episode, env: api/robot_envs.md
      - Servo and handover control: api/robot_control.md
      - Perception pipeline: api/robot_perception.md
