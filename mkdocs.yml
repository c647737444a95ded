site_name: spherejax
site_description: A differentiable JAX toolkit for a sphere rolling without slipping on a surface
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  - pymdownx.highlight
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            heading_level: 3
            members_order: source
            filters: ["!^_"]
  - mkdocs-jupyter:
      include: ["notebooks/*.ipynb"]
      execute: false
      allow_errors: false
      include_source: true
nav:
  - Home: index.md
  - The paper: paper.md
  - The models: models.md
  - Derivations:
      - Contact forces and statuses: contact-forces.md
      - Contact modes: contact-modes.md
      - Orbit analysis: orbit-analysis.md
      - Inverse design: inverse-design.md
  - Architecture: architecture.md
  - Gallery: gallery.md
  - Sweeps at scale: clusters.md
  - Choosing the solver: solvers.md
  - Caches: caches.md
  - Paper audit: paper-audit.md
  - API reference: api.md
  - Notebooks:
      - Special cases: notebooks/01_special_cases.ipynb
      - Drag, energy and the normal force: notebooks/02_drag_energy_normal_force.ipynb
      - The gravity well: notebooks/03_gravity_well_kepler.ipynb
      - Inverse design: notebooks/04_inverse_design.ipynb
      - Sweeps and the separatrix: notebooks/05_sweeps_separatrix.ipynb
      - Beyond the paper: notebooks/06_beyond_the_paper.ipynb
      - Rubber or marble?: notebooks/07_rubber_or_marble.ipynb
      - The rotating saddle trap: notebooks/08_rotating_saddle_trap.ipynb
      - After the lift-off: notebooks/09_after_the_liftoff.ipynb
  - Changelog: changelog.md
