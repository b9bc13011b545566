# The documentation site: the guides in docs/ plus an API reference generated from the
# numpydoc docstrings by mkdocstrings. Build: `mkdocs build --strict` (scripts/test.sh runs
# it into a temporary folder; `mkdocs serve` previews it).
site_name: UncertaintyTrack
site_description: Multi-object tracking (ByteTrack, OC-SORT) that uses the localization uncertainty of detections
docs_dir: docs
theme:
  name: readthedocs
  navigation_depth: 3
markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            extensions:
              # `#:` comments above module constants are their documentation
              - scripts/griffe_docstrings.py:DocstringExtras
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: true
            merge_init_into_class: true
            heading_level: 2
nav:
  - Home: index.md
  - Guides:
      - Trackers: trackers.md
      - Camera motion: camera_motion.md
      - Occlusion: occlusion.md
      - Specification: spec.md
      - Conventions: conventions.md
      - Input policy: input_policy.md
      - File formats: formats.md
      - Offline refinement: offline.md
      - Evaluation: evaluation.md
      - Calibration: calibration.md
      - Pictures: pictures.md
      - probyolox: probyolox.md
      - Training: training.md
      - Reliability: reliability.md
      - Development: development.md
      - Speed: speed.md
      - MOT17 results: results_mot17.md
  - API reference:
      - Overview: api/index.md
      - utrack_core: api/core.md
      - Trackers and presets: api/trackers.md
      - Configurations and TOML: api/config.md
      - Adapters: api/adapters.md
      - Geometry, Kalman, matching: api/geometry.md
      - File formats (io): api/io.md
      - Offline refinement: api/refine.md
      - Evaluation: api/eval.md
      - Calibration: api/calibration.md
      - Pictures (viz): api/viz.md
      - Command-line building blocks: api/cli.md
      - probyolox: api/probyolox.md
  - Changelog: changelog.md
