# Conda environment for `snakemake --sdm conda`: Python 3.11 and the pinned pip
# requirements of environment.txt (the project is pip-based; torch is the CPU build).
# The aedmp package itself must be importable in the environment: run the workflow from
# the repository root after `pip install --no-deps -e .` inside it, or set PYTHONPATH=src.
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -r ../../environment.txt
