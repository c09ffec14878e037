#!/bin/sh
# tools/timed.sh LOG LABEL CMD...: run CMD; on success append "| LABEL | wall seconds |" to LOG
# (the parts/sizes/times table `make demo` writes into out/DEMO.md).
log=$1; label=$2; shift 2
t0=$(date +%s)
"$@" || exit $?
echo "| $label | $(( $(date +%s) - t0 )) |" >> "$log"
