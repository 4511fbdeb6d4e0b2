site_name: minave
site_description: An open-source autopilot and SITL bench for small fixed-wing aircraft
docs_dir: docs
site_dir: site
strict: true
# Generated pages: minave/docs_pages.py renders each <!-- minave:NAME --> marker from the
# parameter specs, the scenario schema, the link's tables and bench/*.json at every build.
hooks:
  - minave/docs_pages.py
theme:
  name: material
  font: false          # no web fonts: the site builds and reads offline
  features:
    - navigation.sections
    - content.code.copy
extra_css:
  - stylesheets/extra.css
plugins:
  - search
  - offline
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Using it:
      - SITL and scenarios: sitl.md
      - Ground stations: ground-stations.md
      - The live view: view.md
      - Tuning the law: tuning.md
      - Campaigns: campaigns.md
      - Logs: logs.md
  - On the aircraft:
      - The daemon and its configuration: daemon.md
      - Deploying to the board: deploying.md
      - Flight safety: safety.md
  - Reference:
      - Parameters: parameters.md
      - MAVLink messages and commands: mavlink.md
      - The law and its theory: law.md
      - Device notes: devices.md
      - The airframe model: airframe.md
      - Benchmarks: benchmarks.md
      - Design and where things go: design.md
