# python -m mkdocs build -f docs/mkdocs.yml --strict   (tests/test_docs.py builds it so, into a temporary folder)
site_name: shakehead
site_description: Keyframed mesh poses -> cubic-spline motion -> Mitsuba 3 frames (EXR/PNG) -> MP4
docs_dir: pages
site_dir: ../out/site
theme:
  name: readthedocs
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Using it:
      - The scene file: scene-file.md
      - Command lines: command-line.md
      - Outputs and the transform list: outputs.md
      - The review page: review-page.md
      - Any asset: assets.md
      - Asset libraries: library.md
      - Motion: motion.md
  - Pictures:
      - Passes and the camera: passes-camera.md
      - Looks and the view transform: looks.md
      - Rendering: rendering.md
      - Picture quality per second: quality.md
  - Jobs and CI:
      - Long jobs: long-jobs.md
      - The diff in CI: diff.md
      - Performance: performance.md
  - Python API: api.md
  - Design: design.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [..]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 3
markdown_extensions:
  - tables
  - toc:
      permalink: true
