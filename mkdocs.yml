# The documentation site: `make docs` builds it offline, in strict mode, into site/.
site_name: rover-bench
site_description: A hardware-in-the-loop bench and ground-support tool for a small exploration rover with a tilting LRF
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false   # pages as .html files: the site browses offline from the file system

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  font: false            # no Google fonts: the build and the pages work offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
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
          paths: [.]
          options:
            show_source: false
            show_if_no_docstring: true
            filters: ["!^_"]
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true

nav:
  - Home: index.md
  - Layout and one run: architecture.md
  - Devices and wire protocols: devices.md
  - The onboard program: onboard.md
  - Telemetry link and recordings: link.md
  - Telemetry packets: telemetry.md
  - Scenarios and criteria: scenarios.md
  - Suites and CI: suites.md
  - Reports: reports.md
  - Slip estimator: slip.md
  - Attitude refinement: refinement.md
  - Ground-support tool: gse.md
  - Campaigns: campaigns.md
  - Benchmarks: benchmarks.md
  - Reproduction of the paper: reproduction.md
  - Conventions: conventions.md
  - Results:
      - Devices and HIL: results/devices.md
      - Estimator and reproduction: results/estimator.md
      - Slip: results/slip.md
      - Ground-support tool: results/gse.md
      - Campaigns: results/campaigns.md
      - Fault catalogue: results/faults.md
      - Fuzzing: results/fuzz.md
  - API:
      - Wire protocols: api/protocols.md
      - Drivers: api/drivers.md
      - Slip stage: api/slip.md
      - Onboard program: api/onboard.md
      - Scenario format: api/scenarios.md
  - Changelog: changelog.md
