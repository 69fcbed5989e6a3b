# Jupyter Book 1.x configuration: https://jupyterbook.org/en/stable/customize/config.html
title: "Deep Reinforcement Learning, Hands-On"
author: the rlcourse authors
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [README.md, _build, .venv, .pytest_cache, "*.egg-info", tests, benchmarks, rlcourse, .ci, runs, "**.ipynb_checkpoints"]

execute:
  # Locally, a notebook re-runs only when its code changed (the cache lives in
  # _build/.jupyter_cache); CI builds from a fresh clone, so it executes all.
  execute_notebooks: cache
  timeout: 300          # seconds per cell
  allow_errors: false
  run_in_temp: false

parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence
    - deflist
    - substitution

bibtex_bibfiles:
  - references.bib

latex:
  latex_documents:
    targetname: rlcourse.tex

html:
  home_page_in_navbar: true
  use_download_button: true

sphinx:
  extra_extensions:
    - sphinx_exercise
  config:
    bibtex_reference_style: author_year
    nb_merge_streams: true
    suppress_warnings: ["mystnb.unknown_mime_type"]
