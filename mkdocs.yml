site_name: vegplan
site_description: Path planning for ground robots through vegetation, learning obstacle costs from proprioception
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guide:
      - Scenarios: scenarios.md
      - The cost model: cost-model.md
      - Planners: planners.md
      - The mission: mission.md
      - Mission events: events.md
      - Command line: cli.md
      - Bridges: bridges.md
      - Learning from bags: learn.md
      - A live ROS 2 node: ros2.md
      - Benchmarks: benchmarks.md
  - Plugins:
      - Writing plugins: plugins.md
  - Reference:
      - Core: api/core.md
      - Plugins and registry: api/plugins.md
      - Planners: api/planners.md
      - Simulators: api/simulators.md
      - Learners: api/learners.md
      - Mission: api/mission.md
      - Bench: api/bench.md
      - Bridges and maps: api/bridges.md
      - Command line: api/cli.md
  - Results: results.md
  - Design notes: design.md
  - Changelog: changelog.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      check_paths: true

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
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
