# Jupyter Book 1.x configuration: https://jupyterbook.org/en/stable/customize/config.html
title: "Deep Reinforcement Learning, Hands-On"
author: the rlcourse authors
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [README.md, _build, _ext, .venv, .pytest_cache, "*.egg-info", tests, benchmarks, rlcourse, .ci, runs, "**.ipynb_checkpoints"]

execute:
  # Locally, a notebook re-runs only when its code changed (the cache lives in
  # _build/.jupyter_cache); CI builds from a fresh clone, so it executes all.
  execute_notebooks: cache
  timeout: 600          # seconds per cell, as nbval's in pyproject.toml: room for a slow machine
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
  use_repository_button: true
  use_issues_button: true

# The one setting that names the repository: the repository, issues and Binder launch buttons all link to it.
# A fork sets its own url here (see book/run.md). Links only: nothing is loaded from these hosts unless a reader
# clicks.
repository:
  url: https://github.com/rlcourse/rlcourse
  branch: main

# Binder builds the environment from binder/requirements.txt. (No Colab button: Colab opens .ipynb files only,
# and the chapters are MyST Markdown.)
launch_buttons:
  notebook_interface: jupyterlab
  binderhub_url: https://mybinder.org

sphinx:
  local_extensions:
    book_fixes: _ext/   # a clean browser console on a first visit (see the module's docstring)
  extra_extensions:
    - sphinx_exercise
    - sphinx.ext.autodoc
    - sphinx.ext.autosummary
    - sphinx.ext.napoleon
    - sphinx.ext.viewcode
    - sphinx-mathjax-offline   # MathJax 3 from a package, copied into _static: math renders offline
  config:
    bibtex_reference_style: author_year
    nb_merge_streams: true
    nb_render_markdown_format: gfm  # a cell's Markdown output (a sweep's table) with GitHub's tables
    suppress_warnings: ["mystnb.unknown_mime_type"]
    autodoc_typehints: none
    autodoc_member_order: bysource
    autodoc_default_options: {"show-inheritance": false}
    napoleon_google_docstring: true
    napoleon_numpy_docstring: false
    add_module_names: false
    autodoc_inherit_docstrings: false   # not torch's or Gymnasium's docstrings on our overrides
    # Names from other projects (no intersphinx: the build needs no network).
    nitpick_ignore_regex:
      - ["py:.*", "(torch|gymnasium|numpy|np|abc|matplotlib|PIL)\\..*"]
