# Jupyter Book 1.x configuration of the saf-book companion.
# Build it with `make book` (papermill executes every notebook into a staging copy
# first, so the book itself never executes anything: execute_notebooks is "off").
title: "Self-excited oscillations under discontinuous forcing — a computational companion"
author: the saf-book contributors
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [_build, .venv, node_modules, "**.ipynb_checkpoints", README.md]

execute:
  execute_notebooks: "off"

parse:
  myst_enable_extensions:
    - amsmath
    - colon_fence
    - dollarmath
    - substitution
  myst_dmath_double_inline: true

bibtex_bibfiles:
  - book/references.bib

html:
  use_multitoc_numbering: true
  home_page_in_navbar: true
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false

launch_buttons:
  notebook_interface: jupyterlab
  binderhub_url: ""
  jupyterhub_url: ""
  colab_url: ""
  thebe: false

repository:
  url: ""
  path_to_book: ""

sphinx:
  # tools/sphinx_ext/, copied into the staging folder by tools/build_book.py
  local_extensions:
    saf_book_html: _ext
  extra_extensions:
    - sphinx.ext.autodoc
    - sphinx.ext.napoleon
    - sphinx-mathjax-offline
  config:
    numfig: true
    math_numfig: true
    numfig_secnum_depth: 1
    autodoc_member_order: bysource
    autodoc_typehints: none
    napoleon_numpy_docstring: true
    napoleon_google_docstring: false
    napoleon_use_rtype: false
    # Nitpicky mode (-n) guards the book's own references (documents, figures,
    # equations, citations).  Python cross-references inside docstrings are best
    # effort: numpydoc type phrases ("array_like", "ndarray (n,)") are prose, and short
    # names such as `Chain.q` are meant for readers of the source.
    nitpick_ignore_regex:
      - [py:.*, ".*"]
    # Vendored JavaScript is copied by tools/build_book.py into the staging copy's
    # _vendor/ folder and served from the book's own vendor/ folder (never a CDN);
    # only pages with widgets load it.
    html_extra_path: [_vendor]
    nb_ipywidgets_js:
      "../vendor/widgets-assets-path.js": {}
      "../vendor/require.min.js": {}
      "../vendor/embed-amd.js": {"data-jupyter-widgets-cdn-only": "true"}
    # The light/dark switch starts from the reader's system setting.
    html_context:
      default_mode: auto
    # These theme options replace the ones Jupyter Book derives from `html:`, so the
    # footer text lives here.
    html_theme_options:
      extra_footer: "Recomputed with <code>saf_core</code>; every number in the prose is glued from the executed notebooks."
      use_download_button: true
      use_fullscreen_button: true
      show_toc_level: 2
      navigation_with_keys: false
