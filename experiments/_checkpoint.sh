# Sourced by the training scripts: a checkpoint's iteration, and a check that it is the budget.
checkpoint_iter() {  # checkpoint_iter CKPT -> its iteration on stdout
  .venv/bin/python -c "import sys, torch
print(torch.load(sys.argv[1], weights_only=False)['iter'])" "$1"
}
require_iter() {  # require_iter CKPT BUDGET: fail, naming both, unless CKPT is iteration BUDGET
  local it
  it=$(checkpoint_iter "$1")
  [[ $it == "$2" ]] || { echo "$1 is iteration $it, not the budget $2" >&2; return 1; }
}
