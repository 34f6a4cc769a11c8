# Table of contents of the saf-book companion (chapters are numbered).
format: jb-book
root: book/intro
parts:
  - caption: The paper, recomputed
    numbered: true
    chapters:
      - file: book/01_overview
      - file: book/02_sdof_sign
      - file: book/03_two_dof
      - file: book/04_three_dof
      - file: book/05_heaviside_4dof
      - file: book/06_appendices
      - file: book/07_beyond
      - file: book/08_near_resonance
      - file: book/09_exact_orbits
  - caption: Reference
    chapters:
      - file: book/reproduction_status
      - file: book/execution_times
      - file: book/performance
      - file: book/cluster
      - file: book/api
      - file: book/bibliography
