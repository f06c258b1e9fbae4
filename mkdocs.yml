site_name: hypermorl_ros
site_description: One hypernet for the whole Pareto set of a robot controller, trained, evaluated and served over ROS 2
docs_dir: docs
strict: true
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
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: docs
      check_paths: true
nav:
  - Home: index.md
  - Install: install.md
  - Tutorial, your robot: tutorial-your-robot.md
  - Robot files: robots.md
  - Training: training.md
  - Evaluation and analysis: evaluation.md
  - ROS 2 serving:
      - Serving and deploying: serving.md
      - sim_bridge: nodes/sim_bridge.md
      - controller: nodes/controller.md
  - The explorer: explorer.md
  - Results: results.md
  - Benchmarks: benchmarks.md
  - Design records:
      - Reproducible arithmetic: design/reproducibility.md
      - The hand-written backward pass: design/backward-pass.md
      - Why no torch.compile: design/no-torch-compile.md
      - The Hopper study: design/hopper-study.md
      - The Humanoid study: design/humanoid-study.md
      - Tchebycheff scalarization: design/tchebycheff.md
  - Reference:
      - Command-line tools: reference/cli.md
      - Training options: reference/training-options.md
      - One word per concept: reference/vocabulary.md
