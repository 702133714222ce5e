# The README's two commands, through the same script as this project's CI: .ci/run installs
# the Debian packages (Python 3.11, chromium, slurm-wlm, munge), builds .venv (torch from
# PyTorch's CPU wheel index, tools/install_torch.py: pip's own Linux wheel is the CUDA
# build), runs `make reproduce PROFILE=ci` in a fresh clone (the newcomer step), `make test`
# and `make test-slurm` (the workflow on a local SLURM cluster). Debian 12 as on the
# project's CI machines; as root, as there.
name: ci
on:
  push:
  pull_request:

jobs:
  test:
    runs-on: ubuntu-latest
    container: debian:bookworm
    timeout-minutes: 90
    steps:
      - uses: actions/checkout@v4
      # No CMU mirror on GitHub: the test session fetches the trials it uses from CMU's
      # site into resources/cmu (validated against config/manifest.tsv); keep them.
      - uses: actions/cache@v4
        with:
          path: resources/cmu
          key: cmu-trials-${{ hashFiles('config/manifest.tsv') }}
      - run: bash .ci/run
