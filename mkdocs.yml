site_name: fleet
site_description: "Multi-robot warehouse fleet planner: shared learned Q-routes, reservation scheduling, MCAP recordings"
repo_name: fleet
docs_dir: docs
# docs/hooks.py and docs/griffe_fences.py are the build's own code, not pages.
exclude_docs: |
  hooks.py
  griffe_fences.py
  __pycache__/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

hooks:
  - docs/hooks.py

markdown_extensions:
  - admonition
  - def_list
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # build/docs-api is laid out by docs/hooks.py: the fleet namespace as its import names.
          paths: [build/docs-api]
          options:
            extensions:
              - docs/griffe_fences.py:DocstringFences
            docstring_style: google
            # fleet's docstrings document several parameters in one line ("starts, goals: ..."),
            # which Google style does not know; the reference shows them as written.
            docstring_options:
              warnings: false
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            members_order: source
            heading_level: 2
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            show_if_no_docstring: false

validation:
  omitted_files: info  # the bench scripts write pages of their own into docs/benchmarks/
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - User guide:
      - Installing: guide/install.md
      - First run: guide/first-run.md
      - Maps and layouts: guide/maps.md
      - Tasks and orders: guide/tasks.md
      - Faults: guide/faults.md
      - Turning robots: guide/turning.md
      - League of Robot Runners problems: guide/lorr.md
      - Sweeps and fleet sizing: guide/sweeps.md
      - Scheduler regression tests: guide/regress.md
      - Recording and Foxglove playback: guide/recording.md
      - Viewing a run without Foxglove: guide/view.md
      - One-shot MAPF planning: guide/plan.md
      - How fleet plans: guide/planning.md
      - The PettingZoo environment: guide/environment.md
  - Python API: python.md
  - Reference:
      - Command line: reference/cli.md
      - File formats: reference/formats.md
      - fleet: reference/api/fleet.md
      - fleet.envs: reference/api/envs.md
      - fleet.planners: reference/api/planners.md
      - fleet.logs: reference/api/logs.md
  - Benchmarks:
      - Benchmark scripts: benchmarks/index.md
      - "Results: Q-learning": benchmarks/qlearning.md
      - "Results: one-shot plans": benchmarks/plan.md
      - "Results: one-shot at scale": benchmarks/oneshot.md
      - "Results: lifelong throughput": benchmarks/lifelong.md
      - "Results: route tables": benchmarks/routes.md
      - "Results: environment speed": benchmarks/env.md
      - Rebuilding the peers: peers.md
  - Development: development.md
