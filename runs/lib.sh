# Shell helpers of the run scripts (sourced).
# newest DIR: the model_<N>.pt of DIR with the largest N (numerically), or nothing.
newest() { ls "$1"/model_*.pt 2>/dev/null | sed 's/.*model_\([0-9]*\)\.pt$/\1 &/' | sort -n | tail -1 | cut -d' ' -f2; }
