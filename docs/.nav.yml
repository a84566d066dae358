# Navigation (mkdocs-awesome-nav). A page listed here appears in this order;
# any other page under docs/ is added after them by the "*" glob, so a new page
# shows up without editing this file. To place a new page, add its file name
# (optionally "Title: file.md") at the right position.
nav:
  - Home: index.md
  - quickstart.md
  - User guide:
      - guide/simulate.md
      - guide/tune.md
      - guide/sweep.md
      - guide/control.md
  - Reference:
      - cli.md
      - configuration.md
      - metrics.md
      - models.md
      - roads.md
  - validation.md
  - performance.md
  - examples.md
  - Python API:
      - api/index.md
      - api/*.md
  - development.md
  - "*"
