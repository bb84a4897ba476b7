# The documentation site: pip install -e ".[docs]" && mkdocs build --strict (CI: .ci/run).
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
  - Environments:
      - target_enclosing: tasks/target_enclosing.md
      - leader_following: tasks/leader_following.md
      - manipulator_consensus: tasks/manipulator_consensus.md
      - delayed_sync: tasks/delayed_sync.md
      - dislodging: tasks/dislodging.md
  - The network layer: network.md
  - Results: RESULTS.md
  - Stress suite: STRESS.md
  - Teaching with mrenvs: instructors.md
  - Performance: PERFORMANCE.md
  - Writing a task: CONTRIBUTING_TASKS.md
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
  # The pages link to repository files outside docs/ (examples/, tests/, the sources):
  # they resolve in a clone (tests/test_docs.py checks every link), not on the site.
  links:
    not_found: info
    anchors: warn
    absolute_links: info
    unrecognized_links: info

markdown_extensions:
  - tables
  - admonition
  - attr_list
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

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
