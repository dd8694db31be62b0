# The documentation site: `make docs` builds it strictly into site/ (tests/docs runs the same
# strict build into a temporary folder as part of `make test`).
site_name: madview
site_description: Previewer for Homeworld (1999) .MAD mesh animations, exactly as the game plays them
docs_dir: docs
site_dir: site
# page.html links (not page/): the built site opens straight from disk
use_directory_urls: false

theme:
  name: material
  font: false          # no web fonts: the site needs no network
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
      accent: amber

extra_css:
  - stylesheets/extra.css

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search

# strict: every warning fails the build, and these make a broken link or anchor a warning
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Tasks:
      - The viewer: viewer.md
      - Render: render.md
      - The game clock and ship state: clock.md
      - Check: check.md
      - Snapshot regression tests: snapshot.md
      - "Authoring: Blender, import, pack": authoring.md
      - .big archives: big.md
      - Export: export.md
  - Reference:
      - File formats: formats.md
      - Game fidelity: fidelity.md
      - Levels of detail: lod.md
      - Finding codes: check-codes.md
      - Python API: api.md
  - Project:
      - Performance: performance.md
      - Robustness: robustness.md
      - Architecture: architecture.md
