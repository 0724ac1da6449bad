site_name: rpmap
site_description: Anti-backlash area maps, drive-force distribution and active stiffness of redundantly actuated parallel robots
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
      base_path: ["."]
      check_paths: true
watch:
  - rpmap
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            heading_level: 2
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
hooks:
  - docs/gen_reference.py
exclude_docs: |
  gen_reference.py
  examples/
nav:
  - Home: index.md
  - User guide:
      - robot: guide/robot.md
      - kinematics: guide/kinematics.md
      - areas: guide/areas.md
      - export and compare: guide/export-compare.md
      - capacity: guide/capacity.md
      - trajectory: guide/trajectory.md
      - simulate: guide/simulate.md
      - stiffness: guide/stiffness.md
      - design: guide/design.md
      - plot: guide/plot.md
      - cable robots: guide/cables.md
  - Command line:
      - Shared behaviour: reference/cli.md
      - JSON output: json.md
  - Files:
      - The robot file: reference/robot-file.md
      - The cycle file: reference/cycle-file.md
      - Result files: reference/result-files.md
  - Failure modes: failure-modes.md
  - Against the thesis: thesis.md
  - Speed: speed.md
  - Tests: tests.md
  - Library:
      - Overview: library.md
      - Examples gallery: gallery.md
  - API reference:
      - rpmap: api/rpmap.md
      - rpmap.robot: api/rpmap.robot.md
      - rpmap.kinematics: api/rpmap.kinematics.md
      - rpmap.feasibility: api/rpmap.feasibility.md
      - rpmap.jobs: api/rpmap.jobs.md
      - rpmap.capacity: api/rpmap.capacity.md
      - rpmap.forces: api/rpmap.forces.md
      - rpmap.stiffness: api/rpmap.stiffness.md
      - rpmap.control: api/rpmap.control.md
      - rpmap.design: api/rpmap.design.md
      - rpmap.io: api/rpmap.io.md
      - rpmap.errors: api/rpmap.errors.md
