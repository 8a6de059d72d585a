site_name: sb3-noisy-a3c
site_description: NoisyA3C for Stable-Baselines3 and a robosuite cup-handover environment
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.highlight
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Installation: installation.md
  - Architecture: architecture.md
  - Modules:
      - NoisyA3C: modules/noisy_a3c.md
      - NoisyPPO: modules/noisy_ppo.md
      - Parallel learners: modules/parallel.md
      - Fast Atari: modules/atari.md
      - NoisyLinear and noise: modules/noisy_linear.md
      - Presets: modules/presets.md
      - Handover scene and pose pipeline: modules/robot.md
      - Servo and handover control: modules/control.md
  - Command line: cli.md
  - Benchmarks: benchmarks.md
