# Shell helpers of the run scripts (sourced).
# newest DIR: the model_<N>.pt of DIR with the largest N (numerically), or nothing (DIR/ or DIR alike).
newest() { ls "${1%/}"/model_*.pt 2>/dev/null | sed 's/.*model_\([0-9]*\)\.pt$/\1 &/' | sort -n | tail -1 | cut -d' ' -f2; }
# vmts ARGS...: the CLI of this tree, or of a frozen copy of the code when VMTS_SRC=path/to/src is set
# (so that editing the tree cannot touch a queued run).
vmts() {
  if [ -n "${VMTS_SRC:-}" ]; then
    .venv/bin/python -c "import sys; sys.path.insert(0, '$VMTS_SRC'); from vmts.cli import main; sys.exit(main())" "$@"
  else
    .venv/bin/vmts "$@"
  fi
}
