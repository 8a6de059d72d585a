site_name: sb3-noisy-a3c
site_description: NoisyA3C for Stable-Baselines3 and a robosuite cup-handover environment
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
extra_css:
  - css/reports.css
# the equations: arithmatex leaves them as \( \) for MathJax, loaded from its CDN (offline the TeX shows as written)
extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js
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
  # the benchmark pages include the committed reports (--8<-- "benchmarks/results/....md"), so a table
  # cannot drift from its result file; a missing file fails the build
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
validation:
  anchors: warn  # a link to a heading that does not exist fails the strict build too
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
  - Installation: installation.md
  - User guides:
      - "Quick start: classic control": guides/classic-control.md
      - "Quick start: Atari": guides/atari.md
      - "Quick start: the robot handover env": guides/robot.md
      - Choosing a preset: settings.md
      - Parallel and multi-machine runs: guides/parallel.md
      - Expected runtimes: guides/runtimes.md
      - Callbacks and logging with parallel learners: callbacks.md
      - Files from other people: security.md
  - Reference:
      - Command line: cli.md
      - Architecture: architecture.md
      - NoisyA3C: modules/noisy_a3c.md
      - NoisyPPO: modules/noisy_ppo.md
      - NoisyRecurrentPPO: modules/noisy_recurrent_ppo.md
      - Parallel learners: modules/parallel.md
      - Fast Atari: modules/atari.md
      - NoisyLinear and noise: modules/noisy_linear.md
      - Presets: modules/presets.md
      - The handover scene: modules/robot.md
      - The camera pose pipeline: modules/perception.md
      - "Servo control: the stepped servo": modules/control.md
      - The handover state machine: modules/handover.md
      - The handover in the scene: modules/episode.md
      - The handover envs: modules/handover_env.md
  - Benchmarks:
      - Overview and the paper's claims: benchmarks.md
      - Constructor defaults: benchmarks/defaults.md
      - "CartPole: steps and Table III": benchmarks/cartpole.md
      - The suite: benchmarks/suite.md
      - Atari learning runs: benchmarks/atari.md
      - Atari throughput: benchmarks/throughput.md
      - Parallel learners: benchmarks/scaling.md
      - Table II and speed: benchmarks/table2.md
      - "Handover: scripted controller": benchmarks/handover.md
      - "Handover: agents": benchmarks/handover_rl.md
  - Notes:
      - All notes: notes/index.md
      - "2026-12-14: CartPole-v0 tuning": notes/2026-12-14-cartpole-tuning.md
      - "2026-12-15: constructor defaults": notes/2026-12-15-constructor-defaults.md
      - "2026-12-18: first Atari runs": notes/2026-12-18-atari-first-runs-and-speed.md
      - "2026-12-19: defaults on a second CPU": notes/2026-12-19-defaults-on-a-second-cpu.md
      - "2026-12-20: the scene's speed": notes/2026-12-20-robot-speed.md
      - "2026-12-20: v1's first agents": notes/2026-12-20-handover-v1-first-agents.md
      - "2026-12-20: NoisyA3C on v1, the funnel": notes/2026-12-20-handover-v1-noisy-a3c-and-the-funnel.md
      - "2026-12-21: other operators": notes/2026-12-21-handover-v1-operators-with-agents.md
      - "2026-12-21: seeds, clipped likelihood": notes/2026-12-21-handover-v1-seeds-and-the-clipped-likelihood.md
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
