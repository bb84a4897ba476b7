# The documentation site: pip install -e ".[docs]" && mkdocs build --strict (CI: .ci/run).
# A dead link, a missing page or anchor fails the strict build (validation below); code
# outside docs/ (examples/, tests/) is included into code.md by pymdownx.snippets, not linked.
site_name: mrenvs
site_description: Multi-robot control tasks from control-theory papers, with the papers' controllers as experts.
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default

nav:
  - Home: index.md
  - Getting started: getting_started.md
  # a task page not listed here joins these (docs/task_pages_hook.py)
  - Environments:
      - target_enclosing: tasks/target_enclosing.md
      - leader_following: tasks/leader_following.md
      - manipulator_consensus: tasks/manipulator_consensus.md
      - delayed_sync: tasks/delayed_sync.md
      - dislodging: tasks/dislodging.md
  - The network layer: network.md
  - Results:
      - Expert vs learned: RESULTS.md
      - target_enclosing: results/target_enclosing.md
      - leader_following: results/leader_following.md
      - manipulator_consensus: results/manipulator_consensus.md
      - delayed_sync: results/delayed_sync.md
      - dislodging: results/dislodging.md
  - Tuning: TUNING.md
  - Stress suite:
      - Where each expert breaks: STRESS.md
      - target_enclosing: stress/target_enclosing.md
      - leader_following: stress/leader_following.md
      - manipulator_consensus: stress/manipulator_consensus.md
      - delayed_sync: stress/delayed_sync.md
      - dislodging: stress/dislodging.md
  - Teaching with mrenvs: instructors.md
  - Performance: PERFORMANCE.md
  - Writing a task: CONTRIBUTING_TASKS.md
  - Example code: code.md
  - API reference:
      - api/index.md
      - Core: api/core.md
      - Robots and network: api/robots_network.md
      - Tasks: api/tasks.md
      - Faces: api/faces.md
      - Experts: api/experts.md
      - Training and benchmarking: api/agents.md
      - Apps: api/apps.md

# The generator scripts live next to the pages they write; they are not pages.
exclude_docs: |
  *.py
  __pycache__/

validation:
  # Under strict: true every warning fails the build, so a link to a page or anchor the site
  # does not have fails it (tests/test_docs.py checks that it does).
  nav:
    omitted_files: info
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

hooks:
  - docs/mathjax_hook.py
  - docs/task_pages_hook.py

extra_javascript:
  - javascripts/mathjax-config.js
  - assets/mathjax/tex-chtml.js

markdown_extensions:
  - tables
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true
      restrict_base_path: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
