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
  - Capabilities in depth:
      - "Tuning: formulation, scenarios": tune.md
      - "Sweeps: plans, scenarios, speed": sweep.md
      - "Controller kit and export to C": control.md
      - "FMUs of plants and controllers": fmu.md
      - "Nonlinear force elements": nonlinear.md
      - "Stationary random-road metrics": stationary.md
      - "Identification from measured data": identify.md
      - "Design under uncertainty: yield, robust tuning": uncertainty.md
  - Reference:
      - cli.md
      - "Study report (report.html)": report.md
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
  - architecture.md
  - development.md
  - "*"
