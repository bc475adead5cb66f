site_name: anchor
site_description: Physically grounded closed-loop mobile manipulation (the ANCHOR framework)
repo_name: anchor
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true
nav:
  - Overview: index.md
  - Quickstart: quickstart.md
  - Bring your own robot: byo-robot.md
  - Configuration reference: configuration.md
  - Simulator backends: simulator.md
  - Benchmarks: benchmarks.md
  - The OK-Robot* baseline: okrobot.md
  - ROS 2 integration: ros2.md
  - Contacts and footprint: contacts.md
  - Limitations: limitations.md
  - API reference:
      - Geometry and errors: api/core.md
      - Interfaces and types: api/interfaces.md
      - World anchors: api/world.md
      - Predicates: api/predicates.md
      - Planning: api/planning.md
      - Reachability: api/reachability.md
      - Alignment: api/alignment.md
      - Recovery and agent: api/agent.md
      - Simulator and reference robot: api/sim.md
      - Evaluation: api/evaluation.md
      - Recording and replay: api/record.md
